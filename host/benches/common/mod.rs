//! What every benchmark binary shares.

/// Runs the benchmarks, refusing first a `FLOCKTUNE_SIMD` the command line
/// refuses (`sim::Registers::checked`): a value naming no registers would
/// otherwise be measured as the CPU's widest.
pub fn main() {
    if let Err(e) = flocktune::sim::Registers::checked() {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
    divan::main();
}
