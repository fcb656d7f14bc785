//! `flocktune inspect` and `flocktune pack`: gain blobs and their TOML twins.

use anyhow::{Context, Result};
use flocktune::files::{read_bounded, read_text_bounded, OutputFile, OutputKind};
use flocktune::input::gains::parse_twin;
use flocktune::limits::MAX_GAINS_BYTES;
use flocktune_firmware::deploy::blob::{self, ValidBlob, VerificationState};
use flocktune_firmware::deploy::policy::GainPolicy;
use flocktune_firmware::deploy::trust::{self, FleetId, Signer, TrustedKeys};
use flocktune_shared::{GainRecord, RobotModel};
use std::path::{Path, PathBuf};

/// Encodes a validated record.
pub(crate) fn encode(record: &GainRecord) -> Result<Vec<u8>> {
    Ok(flocktune::input::blob::encode_blob(record)?)
}

/// Reads and validates a (plain, unsigned) blob file with the firmware's own decoder.
pub(crate) fn read_blob(path: &Path) -> Result<(ValidBlob, usize)> {
    let bytes = read_bounded(path, MAX_GAINS_BYTES)?;
    if bytes.starts_with(&trust::SIGNED_MAGIC) {
        anyhow::bail!(
            "{} is a signed blob: give the gain blob it was signed from (and sign the result again)",
            path.display()
        );
    }
    let valid =
        blob::decode(&bytes).with_context(|| format!("{} is not a valid gain blob", path.display()))?;
    Ok((valid, bytes.len()))
}

/// `flocktune inspect`: every field, as text or one JSON object; a signed
/// blob's key, fleet and sequence too, its signature checked against
/// `trust` (public key files) when any are given; the verdict of the
/// certificate policy asking for `min_trials`; a signed key set's keys.
pub(crate) fn inspect(
    path: &Path,
    json: bool,
    trust: &[PathBuf],
    fleet: Option<FleetId>,
    min_trials: u32,
) -> Result<()> {
    if flocktune::files::FoundKind::of(path).ok().flatten()
        == Some(flocktune::files::FoundKind::Output(flocktune::files::OutputKind::Image))
    {
        return inspect_image(path, json);
    }
    let bytes = read_bounded(path, MAX_GAINS_BYTES)?;
    if bytes.starts_with(&trust::KEY_SET_MAGIC) {
        return inspect_key_set(path, &bytes, json);
    }
    if bytes.starts_with(&trust::KEYS_MAGIC) {
        return inspect_key_store(path, &bytes, json);
    }
    let keys = if trust.is_empty() {
        None
    } else {
        let (keys, fleet) = super::signing::public_keys(trust, fleet)?;
        Some(TrustedKeys::new(&keys, fleet, 0, 1, GainPolicy::DEFAULT).context("--trust")?)
    };
    let opened = trust::open(&bytes, keys.as_ref()).with_context(|| match &keys {
        Some(_) => format!("{} does not pass the check against the --trust keys", path.display()),
        None => format!("{} is not a valid gain blob", path.display()),
    })?;
    let policy = GainPolicy::new(min_trials).unwrap_or_default();
    let (valid, len) = (&opened.blob, bytes.len());
    let envelope = match opened.signer {
        Signer::Unsigned => None,
        Signer::Verified { key, sequence } | Signer::Unchecked { key, sequence } => {
            let fleet = trust::Envelope::parse(&bytes).map(|e| e.fleet).ok();
            Some((key, sequence, fleet, matches!(opened.signer, Signer::Verified { .. })))
        }
    };
    let inner = match envelope {
        Some(_) => trust::Envelope::parse(&bytes).map(|e| e.blob.to_vec()).unwrap_or_default(),
        None => bytes.clone(),
    };
    if json {
        return print_json(valid, len, envelope, &policy);
    }
    print_text(path, valid, len, envelope, &inner, &policy);
    Ok(())
}

/// `inspect` as text.
fn print_text(
    path: &Path,
    valid: &ValidBlob,
    len: usize,
    envelope: EnvelopeSummary,
    inner: &[u8],
    policy: &GainPolicy,
) {
    let r = valid.record();
    let (g, p) = (&r.gains, &r.params);
    if let Some((key, sequence, fleet, checked)) = envelope {
        println!(
            "{}: signed blob, {len} bytes, key {key}, fleet {}, sequence {sequence}, {}",
            path.display(),
            fleet.map_or_else(|| "?".to_owned(), |f| f.to_string()),
            if checked {
                "signature verified by a trusted key"
            } else {
                "signature not checked (give --trust KEY.pub to check it)"
            }
        );
    }
    println!(
        "{}: gain blob, format version {}, {} bytes, CRC ok, contents valid",
        if envelope.is_some() { "inside".to_owned() } else { path.display().to_string() },
        valid.version(),
        inner.len()
    );
    println!("tuned for      {} robots in {}-D on scenario `{}`", r.agents, r.dimension, r.scenario);
    if r.fitness.is_finite() {
        println!("fitness F      {}", r.fitness);
    } else {
        println!("fitness F      unknown");
    }
    println!("seed           {}", r.seed);
    println!(
        "gains          c1a {}  c2a {}  c1b {}  c2b {}  c1t {}  c2t {}",
        g.c1a, g.c2a, g.c1b, g.c2b, g.c1t, g.c2t
    );
    println!(
        "parameters     d {}  r {}  eps {}  a {}  b {}  h_alpha {}  h_beta {}  d_obs {}  r_obs {}",
        p.d, p.r, p.eps, p.a, p.b, p.h_alpha, p.h_beta, p.d_obs, p.r_obs
    );
    let limit = |v: Option<f32>| v.map_or_else(|| "none".to_owned(), |v| v.to_string());
    let robot = &r.robot;
    println!(
        "robot          radius {}  max-speed {}  max-accel {}  actuator-lag {}{}",
        robot.radius,
        limit(robot.max_speed),
        limit(robot.max_accel),
        limit(robot.actuator_lag),
        if *robot == RobotModel::PAPER { " (the paper's)" } else { "" }
    );
    match r.safety {
        Some(f) => println!("safety filter  on: margin {}  gamma {}", f.margin, f.gamma),
        None => println!("safety filter  off"),
    }
    if r.safety.is_some() {
        println!("barriers       {}", barrier_line(r.world.as_ref()));
    }
    match policy.judge(valid) {
        Ok(c) => println!(
            "verification   certified: no contact and no obstacle entry in any of {} trials{}, under a policy of at \
             least {} trials{}; risk per run at most {} (95 % confidence)",
            c.trials(),
            if c.scenarios.len() > 1 { format!(" on {}", covered_names(c)) } else { String::new() },
            policy.min_trials(),
            if c.scenarios.len() > 1 { " on each" } else { "" },
            c.risk_bound().unwrap_or(flocktune_shared::risk::RiskBound::CERTAIN)
        ),
        Err(why) => println!("verification   {}", why.to_string().replacen("unsafe", "UNSAFE", 1).replacen("unverified", "UNVERIFIED", 1)),
    }
    if let Some(c) = valid.verification().certificate() {
        print_certificate(c);
    } else if let Some(old) = legacy_certificate(inner) {
        println!(
            "older certificate (binds no gains): {} trials of {} steps on scenario `{}`, {} with contacts, {} with obstacle entries",
            old.trials, old.steps, old.scenario, old.trials_with_contacts, old.trials_with_obstacle_entries
        );
    }
}

/// The certificate of a version-2 or -3 blob, which the decoder leaves out.
fn legacy_certificate(blob: &[u8]) -> Option<flocktune_shared::certificate::CertificateV3> {
    use flocktune_shared::record::{GainRecordV2, GainRecordV3};
    let version = u16::from_le_bytes([*blob.get(4)?, *blob.get(5)?]);
    let payload = blob.get(blob::HEADER_LEN..blob.len().checked_sub(blob::CRC_LEN)?)?;
    match version {
        2 => postcard::from_bytes::<GainRecordV2>(payload).ok()?.certificate,
        3 => postcard::from_bytes::<GainRecordV3>(payload).ok()?.certificate,
        _ => None,
    }
}

/// A signed key set's contents (its signatures are checked by the robot
/// that trusts the keys: `flocktune update --keys`).
fn inspect_key_set(path: &Path, bytes: &[u8], json: bool) -> Result<()> {
    let set = trust::SignedKeySet::parse(bytes)
        .map_err(|e| anyhow::anyhow!("{} is not a valid signed key set: {e}", path.display()))?;
    let keys = match TrustedKeys::read(set.store) {
        Ok(Some(k)) => k,
        Ok(None) => anyhow::bail!("{} holds an erased key store", path.display()),
        Err(e) => anyhow::bail!("{}: {e}", path.display()),
    };
    let by: Vec<String> = set.signatures().map(|(id, _)| id.to_string()).collect();
    print_keys(path, "signed key set", bytes.len(), &keys, Some(&by), json);
    Ok(())
}

/// `inspect` of a key store file (`flocktune keystore`): the keys it
/// trusts, read as a robot reads its key sector.
fn inspect_key_store(path: &Path, bytes: &[u8], json: bool) -> Result<()> {
    let keys = TrustedKeys::read(bytes)
        .map_err(|e| anyhow::anyhow!("{} is not a valid key store: {e}", path.display()))?
        .ok_or_else(|| anyhow::anyhow!("{} is an erased key store: no keys", path.display()))?;
    print_keys(path, "key store", bytes.len(), &keys, None, json);
    Ok(())
}

/// The keys of a signed key set (with who signed it) or a key store.
fn print_keys(
    path: &Path,
    kind: &str,
    len: usize,
    keys: &TrustedKeys,
    signed_by: Option<&[String]>,
    json: bool,
) {
    let ids: Vec<String> = keys.keys().iter().map(|k| k.id().to_string()).collect();
    if json {
        let mut v = serde_json::json!({
            "fleet": keys.fleet().to_string(),
            "epoch": keys.epoch(),
            "threshold": keys.threshold(),
            "min_trials": keys.policy().min_trials(),
            "keys": ids,
        });
        match signed_by {
            Some(by) => {
                v["key_set"] = true.into();
                v["signed_by"] = by.into();
            }
            None => v["key_store"] = true.into(),
        }
        println!("{v}");
        return;
    }
    println!("{}: {kind}, {len} bytes", path.display());
    println!("fleet          {}", keys.fleet());
    println!("epoch          {}", keys.epoch());
    println!("keys           {} (threshold {} for the next key set)", ids.join(", "), keys.threshold());
    println!("policy         certificates of at least {} trials", keys.policy().min_trials());
    if let Some(by) = signed_by {
        println!("signed by      {} (checked by the robot against the keys it trusts)", by.join(", "));
    }
}

/// A slot's or key sector's name.
fn slot_name(s: flocktune_firmware::deploy::slots::SlotId) -> String {
    format!("{s:?}")
}

/// The key id and sequence of a signed blob.
fn signer_of(o: &trust::Opened) -> Option<(trust::KeyId, u32)> {
    match o.signer {
        Signer::Unsigned => None,
        Signer::Verified { key, sequence } | Signer::Unchecked { key, sequence } => Some((key, sequence)),
    }
}

/// `inspect --json` of a firmware image.
fn image_json(
    image: &flocktune::image::Image,
    keys: Option<&(flocktune_firmware::deploy::slots::SlotId, TrustedKeys)>,
    policy: &GainPolicy,
    running: Option<&(flocktune_firmware::deploy::slots::SlotId, trust::Opened)>,
    dimensions: &[u8],
) -> serde_json::Value {
    serde_json::json!({
        "image": true,
        "board": image.board().name(),
        "signed_updates": image.has_signed_updates(),
        "safety_filter": image.runs_safety_filter(),
        "dimensions": dimensions,
        "min_trials": policy.min_trials(),
        "keys": keys.map(|(sector, k)| serde_json::json!({
            "sector": slot_name(*sector),
            "fleet": k.fleet().to_string(),
            "epoch": k.epoch(),
            "threshold": k.threshold(),
            "ids": k.keys().iter().map(|key| key.id().to_string()).collect::<Vec<_>>(),
        })),
        "running": running.map(|(s, o)| {
            let r = o.blob.record();
            serde_json::json!({
                "slot": slot_name(*s),
                "agents": r.agents,
                "dimension": r.dimension,
                "scenario": r.scenario.as_str(),
                "signed_by": signer_of(o).map(|(k, _)| k.to_string()),
                "sequence": signer_of(o).map(|(_, q)| q),
                "verification": VerificationState::of(&policy.judge(&o.blob)).name(),
                "risk_bound": o.blob.verification().certificate().and_then(|c| c.risk_bound()).map(|b| b.probability()),
            })
        }),
    })
}

/// `inspect` of a firmware image: what a robot booted from it trusts,
/// which policy it holds gains to, and which gains it runs.
fn inspect_image(path: &Path, json: bool) -> Result<()> {
    let image = flocktune::image::Image::read(path)
        .with_context(|| format!("{} is not a flocktune firmware image", path.display()))?;
    let keys = image.keys().with_context(|| format!("{}: its key sectors", path.display()))?;
    let policy = image.policy()?;
    let running = image.running().with_context(|| format!("{}: its gain slots", path.display()))?;
    let dimensions: Vec<u8> = [2u8, 3].into_iter().filter(|&d| image.serves_dimension(d)).collect();
    if json {
        println!("{}", image_json(&image, keys.as_ref(), &policy, running.as_ref(), &dimensions));
        return Ok(());
    }
    println!("{}: firmware image", path.display());
    println!("board          {} (QEMU machine {})", image.board().name(), image.board().qemu_machine());
    let (slot, signer) = (slot_name, signer_of);
    let dims: Vec<String> = dimensions.iter().map(|d| format!("{d}-D")).collect();
    println!(
        "builds         {} flocks{}{}",
        dims.join(" and "),
        if image.runs_safety_filter() { ", the safety filter" } else { "" },
        if image.has_signed_updates() {
            ", signed updates"
        } else {
            ", no signed updates (runs a plain blob in slot A)"
        }
    );
    println!("policy         certificates of at least {} trials", policy.min_trials());
    match &keys {
        Some((sector, k)) => {
            let ids: Vec<String> = k.keys().iter().map(|key| key.id().to_string()).collect();
            println!(
                "keys           fleet {}, epoch {}, keys {} (threshold {}), from key sector {}",
                k.fleet(),
                k.epoch(),
                ids.join(", "),
                k.threshold(),
                slot(*sector)
            );
        }
        None if image.has_signed_updates() => {
            println!("keys           none: it runs no gains until provisioned (flocktune flash --trust)")
        }
        None => {}
    }
    match &running {
        Some((s, o)) => {
            let r = o.blob.record();
            let by =
                signer(o).map_or_else(String::new, |(k, q)| format!(", signed by key {k}, sequence {q}"));
            let verdict = policy.judge(&o.blob).map_or_else(
                |why| format!("not certified: {why}"),
                |c| format!("certified, {}", risk_words(c)),
            );
            println!(
                "runs           slot {}: gains for {} robots in {}-D on `{}`{by}; {verdict}",
                slot(*s),
                r.agents,
                r.dimension,
                r.scenario
            );
        }
        None => println!("runs           no gains"),
    }
    Ok(())
}

/// A signed blob's key id, sequence, fleet and whether its signature was checked.
type EnvelopeSummary = Option<(trust::KeyId, u32, Option<FleetId>, bool)>;

/// `inspect --json`: one object.
fn print_json(valid: &ValidBlob, len: usize, envelope: EnvelopeSummary, policy: &GainPolicy) -> Result<()> {
    let opened = flocktune::input::blob::OpenedBlob {
        blob: valid.clone(),
        envelope: envelope.map(|(key, sequence, fleet, checked)| flocktune::input::blob::EnvelopeInfo {
            key,
            sequence,
            fleet,
            checked,
        }),
        len,
    };
    println!("{}", opened.describe(policy)?);
    Ok(())
}

/// The scenarios a certificate covers, for a sentence (`a` and `b`).
pub(crate) fn covered_names(c: &flocktune_shared::Certificate) -> String {
    flocktune::verify::made_for::quoted_names(c.scenarios.iter().map(|s| s.scenario.as_str()))
}

/// The certificate's risk bound in words (rule V4): on one scenario from
/// its trials, on several the largest of their own bounds.
pub(crate) fn risk_words(c: &flocktune_shared::Certificate) -> String {
    let Some(b) = c.risk_bound() else { return "no trials: no bound on the risk".to_owned() };
    match c.scenarios.as_slice() {
        [one] => format!(
            "risk of a contact or obstacle entry per run at most {b} (95 % confidence, {} failing of {} trials)",
            one.failing_trials(),
            one.trials
        ),
        parts => {
            let each: Vec<String> = parts
                .iter()
                .map(|s| format!("{} failing of {} on `{}`", s.failing_trials(), s.trials, s.scenario))
                .collect();
            format!(
                "risk of a contact or obstacle entry per run at most {b} on any of its {} scenarios (95 % \
                 confidence, each from its own trials: {})",
                parts.len(),
                each.join(", ")
            )
        }
    }
}

/// One line per covered scenario: its trials, steps, seed and findings.
pub(crate) fn covered_lines(c: &flocktune_shared::Certificate) -> Vec<String> {
    c.scenarios
        .iter()
        .map(|s| {
            format!(
                "{} trials of {} steps on `{}` (seed {}), {} with contacts, {} with obstacle entries, worst separation {}",
                s.trials,
                s.steps,
                s.scenario,
                s.seed,
                s.trials_with_contacts,
                s.trials_with_obstacle_entries,
                separation(s.worst_separation)
            )
        })
        .collect()
}

/// The certificate, line by line: each covered scenario's trials, then
/// the conditions, disturbances, bound and subject they share.
fn print_certificate(c: &flocktune_shared::Certificate) {
    if c.scenarios.len() > 1 {
        println!("covers         {} scenarios: {}", c.scenarios.len(), covered_names(c));
    }
    for s in &c.scenarios {
        println!(
            "certificate    {} trials of {} steps on scenario `{}`, seed {}",
            s.trials, s.steps, s.scenario, s.seed
        );
        let f = &s.scenario_facts;
        println!("scenario       {} steps of dt {}, {} obstacles", f.steps, f.dt, f.obstacles);
        println!(
            "trials with    contacts {} of {}, obstacle entries {} of {}",
            s.trials_with_contacts, s.trials, s.trials_with_obstacle_entries, s.trials
        );
        match s.worst_clearance {
            Some(clearance) => {
                println!(
                    "worst          separation {}, obstacle clearance {clearance}",
                    separation(s.worst_separation)
                )
            }
            None => println!("worst          separation {} (no obstacles)", separation(s.worst_separation)),
        }
    }
    println!("conditions     {}", conditions(&c.conditions));
    let d = &c.disturbance;
    println!(
        "disturbance    position-noise {}  velocity-noise {}  delay {}  loss {}",
        d.position_noise, d.velocity_noise, d.delay, d.loss
    );
    println!("risk bound     {}", risk_words(c));
    println!("subject        {} (the digest of the record it certifies: it matches)", c.subject);
}

/// Trial conditions in words.
fn conditions(t: &flocktune_shared::conditions::TrialConditions) -> String {
    use flocktune_shared::conditions::{StartRule, TargetPull, UpdateRule};
    format!(
        "dt {}, {}, {} target term, {}",
        t.dt,
        match t.update {
            UpdateRule::Paper => "the paper's update".to_owned(),
            UpdateRule::Symplectic(n) => format!("symplectic update in {n} sub-steps"),
            UpdateRule::Exact => "the exact motion (u held, lag integrated)".to_owned(),
        },
        match t.target {
            TargetPull::Linear => "linear",
            TargetPull::Bounded => "bounded",
        },
        match t.start {
            StartRule::Uniform => "uniform starts (bodies may start in contact)",
            StartRule::Apart => "starts with bodies apart",
        }
    )
}

/// `flocktune pack`: a TOML twin to a blob; a certificate that does not
/// bind the twin's gains is left out, and said so.
pub(crate) fn pack(input: &Path, output: &Path, force: bool) -> Result<()> {
    let out = OutputFile::check(output, &[input], OutputKind::Blob, force)?;
    let raw = read_bounded(input, MAX_GAINS_BYTES)?;
    if raw.starts_with(&blob::MAGIC) || raw.starts_with(&trust::SIGNED_MAGIC) {
        anyhow::bail!(
            "{} is already a gain blob; pack reads a TOML twin (`flocktune inspect` shows a blob)",
            input.display()
        );
    }
    let text = read_text_bounded(input, MAX_GAINS_BYTES)?;
    let parsed = parse_twin(&text).with_context(|| format!("gains file {}", input.display()))?;
    let bytes = encode(parsed.blob.record())?;
    out.write(&bytes)?;
    if let Some(why) = parsed.dropped {
        eprintln!("warning: {}: {why}; the blob is written without it, as unverified gains", input.display());
    }
    let state = VerificationState::of(&GainPolicy::DEFAULT.judge(&parsed.blob));
    println!("wrote {} ({} bytes, {} gains)", output.display(), bytes.len(), state.name());
    Ok(())
}

/// A certificate's worst separation as people read it: `f32::MAX` means no
/// two robots ever came within the sensing range.
pub(crate) fn separation(d: f32) -> String {
    if d >= f32::MAX {
        "none within r (no two robots ever came within the sensing range)".to_owned()
    } else {
        d.to_string()
    }
}

/// The barriers a blob's filter imposes, as `inspect` prints them.
fn barrier_line(world: Option<&flocktune_shared::barriers::World>) -> String {
    use flocktune_shared::barriers::Cooperation;
    let Some(w) = world else { return "continuous (rules S1, S2)".to_owned() };
    let mut s = format!("sampled (rules S5 to S13) for dt {} and {:?} motion", w.dt, w.update);
    match w.cooperation {
        Cooperation::Shared => s += ", shared with neighbours",
        Cooperation::Braking => {
            s += ", shared with neighbours, braking to rest where the braking check fails (rule S14)"
        }
        Cooperation::BrakingWithAccelerations => {
            s += ", shared with neighbours, braking to rest where the braking check fails (rule S14), accelerations sent (rule S15)"
        }
        Cooperation::Alone { neighbour_accel } => {
            s += &format!(", neighbours not counted on (pull up to {neighbour_accel})")
        }
    }
    if let Some(sight) = w.sight {
        s += &format!(", kept within sight {sight}");
    }
    let d = &w.disturbance;
    s += &format!(
        "; sensing noise {} and {}, delay {}, loss {}",
        d.position_noise, d.velocity_noise, d.delay, d.loss
    );
    use flocktune_firmware::deploy::build::unrunnable_barriers;
    if let Some(why) = unrunnable_barriers(world, true) {
        s += &format!(" (images do not run them: {why})");
    } else if unrunnable_barriers(world, false).is_some() {
        s += " (images run them only where built with the sent-accelerations feature, which the default image is not)";
    }
    s
}
