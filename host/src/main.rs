//! `flocktune`: simulate flocks of firmware flocking controllers, tune their
//! gains, and deploy them (the command line is in `cli/`, the work in the
//! `flocktune` library).

#![warn(clippy::too_many_lines)]

mod cli;

fn main() -> std::process::ExitCode {
    cli::main()
}
