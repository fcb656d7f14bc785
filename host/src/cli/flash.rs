//! `flocktune flash`: a gain blob (and keys) into a firmware image, under
//! the image's certificate policy and the host's checks
//! (`flocktune::image::flash`).

use super::robot::FlashedRobotArgs;
use super::FleetArg;
use anyhow::{Context, Result};
use flocktune::files::{read_bounded, OutputFile, OutputKind};
use flocktune::image::{self, FlashPolicy, Image, Provision};
use flocktune::limits::{MAX_GAINS_BYTES, MAX_TRIALS};
use flocktune_firmware::deploy::trust::Signer;
use std::path::{Path, PathBuf};

#[derive(clap::Args)]
pub(crate) struct FlashArgs {
    /// The firmware image (the ELF built from firmware/image:
    /// firmware/image/target/thumbv7em-none-eabihf/release/flocktune-image).
    #[arg(long)]
    image: PathBuf,
    /// The gain blob (signed, for an image built with signed updates).
    #[arg(long)]
    gains: PathBuf,
    /// Provision this public key file into the image (repeatable; up to 4;
    /// replaces the keys the image trusted): the image then runs only gains
    /// signed by one of them for their fleet.
    #[arg(long, value_name = "KEY.pub")]
    trust: Vec<PathBuf>,
    /// The fleet the provisioned keys are for [default: the key files'].
    #[arg(long, requires = "trust")]
    fleet: Option<FleetArg>,
    /// How many of the provisioned keys must sign a key set that replaces them.
    #[arg(long, requires = "trust", default_value_t = 1, value_parser = super::args::count::<u8>(1, 4), allow_negative_numbers = true)]
    threshold: u8,
    /// The fewest verification trials a certificate may rest on, provisioned
    /// with the keys [default: the image's built-in policy's, 100 unless it
    /// was built with FLOCKTUNE_MIN_TRIALS].
    #[arg(long, requires = "trust", allow_negative_numbers = true, value_parser = super::args::count::<u32>(1, i64::from(MAX_TRIALS)))]
    min_trials: Option<u32>,
    /// The image to write, with the gains in its slot.
    #[arg(short, long)]
    output: PathBuf,
    /// The robot being flashed.
    #[command(flatten)]
    robot: FlashedRobotArgs,
    /// Flash anyway gains that are not certified, another robot's gains and
    /// gains asking for a filter the image lacks, with a warning; the image
    /// then boots reporting them unverified or unsafe.
    #[arg(long)]
    allow_unverified: bool,
    /// Flash gains of a lower sequence number than the image runs.
    #[arg(long)]
    allow_rollback: bool,
    /// Refuse gains whose certificate bounds the risk of a contact or
    /// obstacle entry per run (95 % Clopper-Pearson upper bound) above P: a
    /// probability (0.005) or a percentage (0.5%).
    #[arg(long, value_name = "P", value_parser = super::parse::risk, allow_hyphen_values = true)]
    max_risk: Option<flocktune_shared::risk::RiskBound>,
    /// Write over a file that is no firmware image (never over a key).
    #[arg(long)]
    force: bool,
}

pub(crate) fn flash(args: &FlashArgs) -> Result<()> {
    let mut inputs: Vec<&Path> = vec![&args.image, &args.gains];
    inputs.extend(args.trust.iter().map(PathBuf::as_path));
    let out = OutputFile::check(&args.output, &inputs, OutputKind::Image, args.force)?;
    let robot = args.robot.model()?;
    let provision = if args.trust.is_empty() {
        None
    } else {
        let (keys, fleet) = super::signing::public_keys(&args.trust, args.fleet.map(|f| f.0))?;
        Some(Provision { keys, fleet, threshold: args.threshold, min_trials: args.min_trials })
    };
    let policy = FlashPolicy {
        allow_unverified: args.allow_unverified,
        allow_rollback: args.allow_rollback,
        max_risk: args.max_risk,
    };
    let context = || format!("cannot flash {} into {}", args.gains.display(), args.image.display());
    let image = Image::read(&args.image).with_context(context)?;
    let blob = read_bounded(&args.gains, MAX_GAINS_BYTES)?;
    let flashed = image::flash(image, &blob, robot, policy, provision.as_ref()).with_context(context)?;
    out.write(flashed.image.bytes())?;
    super::output_only_from_here();
    match &flashed.keys {
        Some(keys) => {
            let ids: Vec<String> = keys.keys().iter().map(|k| k.id().to_string()).collect();
            println!(
                "trusted keys: {} for fleet {} (epoch {}, threshold {}; the image runs only gains signed by one of them)",
                ids.join(", "),
                keys.fleet(),
                keys.epoch(),
                keys.threshold()
            );
        }
        None => println!("trusted keys: none (an image built without signed updates runs plain gain blobs)"),
    }
    match flashed.signer {
        Signer::Unsigned => {}
        Signer::Verified { key, sequence } => println!("signature: verified, key {key}, sequence {sequence}"),
        Signer::Unchecked { key, sequence } => {
            println!("signature: key {key}, sequence {sequence}, not checked")
        }
    }
    for refusal in &flashed.overridden {
        let flag = refusal.override_flag().unwrap_or("--allow-unverified");
        eprintln!("warning: {flag}: flashed although {refusal}");
    }
    if let Some(c) = &flashed.certificate {
        println!(
            "certificate: {}; {}",
            super::gains::covered_lines(c).join("; "),
            super::gains::risk_words(c)
        );
    }
    // Gains flashed over a refusal are named by it, never "certified".
    let what = if flashed.overridden.is_empty() {
        format!("{} gains", flashed.verification.name())
    } else {
        format!("{} gains flashed over {} refusal(s)", flashed.verification.name(), flashed.overridden.len())
    };
    println!(
        "wrote {}: {} bytes of {what} (the image's policy: certificates of at least {} trials) at {:#010x} (slot of {} bytes)",
        args.output.display(),
        flashed.blob_len,
        flashed.policy.min_trials(),
        flashed.slot.address,
        flashed.slot.len
    );
    Ok(())
}
