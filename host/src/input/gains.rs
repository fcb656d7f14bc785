//! Gains as a user gives them: `paper` (the Table I row for the flock
//! size), a gain blob, a TOML file of the six gains, or a blob's TOML twin
//! (what `flocktune pack` turns into a blob and `optimize` writes beside
//! each blob).

use super::InputError;
use crate::files::read_bounded;
use crate::limits::{MAX_GAINS_BYTES, MAX_NAME_LEN};
use flocktune_firmware::deploy::blob::{self, BlobError, ValidBlob};
use flocktune_shared::barriers::{Cooperation, World};
use flocktune_shared::certificate::{CertificateV3, CertificateV5, ScenarioTrials};
use flocktune_shared::conditions::{StartRule, TargetPull, TrialConditions, UpdateRule};
use flocktune_shared::robot::{Disturbance, ValidRobot};
use flocktune_shared::verdict::Uncertified;
use flocktune_shared::{
    Certificate, FlockParams, GainRecord, Gains, GainsError, RobotModel, SafetySettings, ValidGains,
    ValidParams,
};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::path::PathBuf;

/// Where gains come from (`--gains`).
#[derive(Clone, Debug, PartialEq)]
pub enum GainSource {
    /// The paper's Table I row for the flock size.
    Paper,
    /// A gain blob, a TOML gains file or a blob's twin.
    File(PathBuf),
    /// The six gains given as values (the Python package's `gains=` dict),
    /// checked when loaded.
    Values(Gains),
}

impl std::fmt::Display for GainSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Paper => f.write_str("paper"),
            Self::File(p) => write!(f, "{}", p.display()),
            Self::Values(_) => f.write_str("the gains given"),
        }
    }
}

impl std::str::FromStr for GainSource {
    type Err = std::convert::Infallible;
    /// `paper`, or else a path.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Ok(if s == "paper" { Self::Paper } else { Self::File(PathBuf::from(s)) })
    }
}

/// The human-readable twin of a gain blob (format version 4).
///
/// Its `[robot]` and `[certificate]` tables use the keys of a scenario
/// file's `[robot]` and `[disturbance]` tables (`max-speed`,
/// `trials-with-contacts`, ...). A twin of format version 1 to 3 is read
/// as [`LegacyTwin`].
///
/// `C` is its certificate's form: a [`Certificate`] of the scenarios it
/// covers (format 6), or the [`CertificateV5`] of one scenario that a
/// version-4 or -5 twin carries.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GainTwin<C = Certificate> {
    /// Blob format version the twin describes (`pack` writes 6; a
    /// version-4 or -5 twin reads with its certificate dropped: it bound
    /// that version's bytes; a version-4 one has no `[world]`).
    #[serde(default = "current_version")]
    pub format_version: u16,
    /// Dimension the gains are for (2 or 3).
    pub dimension: u8,
    /// Flock size the gains are for.
    pub agents: u32,
    /// Scenario they were tuned on.
    #[serde(default = "custom")]
    pub scenario: String,
    /// Fitness F they reached (omitted: unknown).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fitness: Option<f32>,
    /// The optimiser's seed.
    #[serde(default, with = "flocktune_shared::wide")]
    pub seed: u64,
    /// The six gains.
    pub gains: Gains,
    /// The flocking parameters (omitted: the paper's).
    #[serde(default)]
    pub params: FlockParams,
    /// The robot the gains are for (omitted: the paper's).
    #[serde(default)]
    pub robot: RobotModel,
    /// The safety filter the robots run (omitted: none).
    #[serde(default)]
    pub safety: Option<SafetySettings>,
    /// The sampled world the filter's barriers are derived for (omitted:
    /// the continuous barriers).
    #[serde(default)]
    pub world: Option<World>,
    /// What verifying the gains found, how the trials ran, and the digest
    /// that binds it to the rest (omitted: unverified).
    #[serde(default = "Option::default")]
    pub certificate: Option<C>,
}

/// A twin of format version 1 to 3: its certificate, if any, binds no
/// gains (`pack` writes its gains unverified).
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LegacyTwin {
    /// 1, 2 or 3.
    pub format_version: u16,
    /// Dimension the gains are for (2 or 3).
    pub dimension: u8,
    /// Flock size the gains are for.
    pub agents: u32,
    /// Scenario they were tuned on.
    #[serde(default = "custom")]
    pub scenario: String,
    /// Fitness F they reached (omitted: unknown).
    #[serde(default)]
    pub fitness: Option<f32>,
    /// The optimiser's seed.
    #[serde(default, with = "flocktune_shared::wide")]
    pub seed: u64,
    /// The six gains.
    pub gains: Gains,
    /// The flocking parameters (omitted: the paper's).
    #[serde(default)]
    pub params: FlockParams,
    /// The robot the gains are for (omitted: the paper's; version 2 and 3).
    #[serde(default)]
    pub robot: RobotModel,
    /// The older certificate (version 2 and 3).
    #[serde(default)]
    pub certificate: Option<CertificateV3>,
    /// The safety filter (version 3).
    #[serde(default)]
    pub safety: Option<SafetySettings>,
    /// How the certificate's trials ran (version 3).
    #[serde(default)]
    pub conditions: Option<TrialConditions>,
}

fn current_version() -> u16 {
    blob::VERSION
}

fn custom() -> String {
    "custom".to_owned()
}

/// What is wrong with a gains file.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum GainsFileError {
    /// Neither a gain blob nor UTF-8 text.
    NotText,
    /// A gain blob that fails the firmware's checks.
    Blob(BlobError),
    /// A signed blob whose envelope is malformed (its signature is not
    /// checked here: a simulation trusts the file it is given).
    Envelope(flocktune_firmware::deploy::trust::EnvelopeError),
    /// A twin whose record fails the checks a blob's contents must pass.
    Twin(BlobError),
    /// The twin's scenario name is longer than [`MAX_NAME_LEN`] bytes.
    NameTooLong(usize),
    /// A twin of format version 1 with a `[robot]`, `[certificate]`,
    /// `[safety]` or `[conditions]` table (named), which a version-1 blob cannot carry.
    NotInVersion1(&'static str),
    /// A twin of format version 2 with a `[safety]` or `[conditions]`
    /// table (named), which a version-2 blob cannot carry.
    NotInVersion2(&'static str),
    /// A twin of format version 4 with a `[world]` table (named), which a
    /// version-4 blob cannot carry.
    NotInVersion4(&'static str),
    /// A twin of a format version this flocktune does not know.
    UnsupportedVersion(i64),
    /// The `[certificate]` table has more `[[certificate.scenarios]]` than
    /// a certificate covers.
    TooManyScenarios(usize),
    /// Malformed TOML, or not the structure of its format (the parser's
    /// message, with line and column). A file with a `[gains]` table is
    /// read as a twin, any other as the six gains.
    Toml(String),
    /// The six gains break a rule of [`Gains::validate`].
    Invalid(GainsError),
}

impl fmt::Display for GainsFileError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NotText => f.write_str("neither a gain blob nor text"),
            Self::Blob(e) => write!(f, "not a valid gain blob: {e}"),
            Self::Envelope(e) => e.fmt(f),
            Self::Twin(e) => write!(f, "the blob it describes would be invalid: {e}"),
            Self::NameTooLong(n) => {
                write!(f, "the scenario name is {n} bytes long; at most {MAX_NAME_LEN} are allowed")
            }
            Self::TooManyScenarios(n) => write!(
                f,
                "[certificate] has {n} [[certificate.scenarios]]; a certificate covers at most {}",
                flocktune_shared::certificate::MAX_COVERED_SCENARIOS
            ),
            Self::NotInVersion1(table) => {
                write!(
                    f,
                    "format_version 1 has no [{table}] table; write format_version = {}",
                    blob::RECORD_VERSION
                )
            }
            Self::NotInVersion2(table) => {
                write!(
                    f,
                    "format_version 2 has no [{table}] table; write format_version = {}",
                    blob::RECORD_VERSION
                )
            }
            Self::NotInVersion4(table) => {
                write!(
                    f,
                    "format_version 4 has no [{table}] table; write format_version = {}",
                    blob::RECORD_VERSION
                )
            }
            Self::UnsupportedVersion(v) => {
                write!(f, "format_version {v} is not one this flocktune reads (1 to {})", blob::VERSION)
            }
            Self::Toml(e) => write!(f, "malformed: {}", e.trim_end()),
            Self::Invalid(e) => write!(f, "invalid gains: {e}"),
        }
    }
}

impl std::error::Error for GainsFileError {}

/// A twin read: the blob it describes, and the certificate it carried
/// that does not bind the gains (one of an older format, or one whose
/// digest is not theirs), which the blob leaves out.
#[derive(Clone, Debug, PartialEq)]
pub struct ParsedTwin {
    /// The blob, with a certificate only if it binds the gains.
    pub blob: ValidBlob,
    /// Why the twin's certificate was left out, if it was.
    pub dropped: Option<Uncertified>,
}

impl GainTwin {
    /// The twin of a record, of the format version its blob is written in.
    pub fn of(record: &GainRecord) -> Self {
        Self {
            format_version: blob::written_version(record),
            dimension: record.dimension,
            agents: record.agents,
            scenario: record.scenario.as_str().to_owned(),
            fitness: record.fitness.is_finite().then_some(record.fitness),
            seed: record.seed,
            gains: record.gains,
            params: record.params,
            robot: record.robot,
            safety: record.safety,
            world: record.world,
            certificate: record.certificate.clone(),
        }
    }

    /// The record the twin describes, checked as a blob's contents are
    /// ([`ValidBlob::from_record`]); a certificate that does not bind it
    /// is left out, and said so.
    pub fn record(&self) -> Result<ParsedTwin, GainsFileError> {
        if !(blob::RECORD_VERSION..=blob::VERSION).contains(&self.format_version) {
            return Err(GainsFileError::UnsupportedVersion(i64::from(self.format_version)));
        }
        let scenario = heapless::String::try_from(self.scenario.as_str())
            .map_err(|_| GainsFileError::NameTooLong(self.scenario.len()))?;
        let record = GainRecord {
            dimension: self.dimension,
            agents: self.agents,
            params: self.params,
            gains: self.gains,
            scenario,
            fitness: self.fitness.unwrap_or(f32::NAN),
            seed: self.seed,
            robot: self.robot,
            safety: self.safety,
            world: self.world,
            certificate: self.certificate.clone(),
        };
        let valid = ValidBlob::from_record(record.clone()).map_err(GainsFileError::Twin)?;
        if let blob::Verification::Unverified(why @ Uncertified::Mismatch) = valid.verification() {
            let plain = GainRecord { certificate: None, ..record };
            let blob = ValidBlob::from_record(plain).map_err(GainsFileError::Twin)?;
            return Ok(ParsedTwin { blob, dropped: Some(why) });
        }
        Ok(ParsedTwin { blob: valid, dropped: None })
    }

    /// The twin as TOML, with a header comment naming its blob. Numbers are
    /// written in their shortest `f32` form, so reading the twin back gives
    /// the same bits; a seed above `i64::MAX` (TOML's largest integer) is
    /// written as a string of its digits.
    pub fn to_toml(&self, blob_name: &str) -> String {
        let (g, p) = (&self.gains, &self.params);
        let mut s = format!(
            "# flocktune gains: the human-readable twin of {blob_name}.\n\
             # `flocktune pack` turns this file back into the blob; a change to any\n\
             # value unbinds the certificate (pack then writes the gains unverified).\n\
             format_version = {}\ndimension = {}\nagents = {}\nscenario = {}\n",
            self.format_version,
            self.dimension,
            self.agents,
            toml::Value::String(self.scenario.clone()),
        );
        if let Some(fitness) = self.fitness {
            s += &format!("fitness = {fitness:?}\n");
        }
        s += &format!("seed = {}\n\n[gains]\n", wide_toml(self.seed));
        for (name, v) in
            [("c1a", g.c1a), ("c2a", g.c2a), ("c1b", g.c1b), ("c2b", g.c2b), ("c1t", g.c1t), ("c2t", g.c2t)]
        {
            s += &format!("{name} = {v:?}\n");
        }
        s += "\n[params]\n";
        for (name, v) in [
            ("d", p.d),
            ("r", p.r),
            ("eps", p.eps),
            ("a", p.a),
            ("b", p.b),
            ("h_alpha", p.h_alpha),
            ("h_beta", p.h_beta),
            ("d_obs", p.d_obs),
            ("r_obs", p.r_obs),
        ] {
            s += &format!("{name} = {v:?}\n");
        }
        let r = &self.robot;
        s += &format!("\n[robot]\nradius = {:?}\n", r.radius);
        for (name, v) in
            [("max-speed", r.max_speed), ("max-accel", r.max_accel), ("actuator-lag", r.actuator_lag)]
        {
            if let Some(v) = v {
                s += &format!("{name} = {v:?}\n");
            }
        }
        if let Some(f) = &self.safety {
            s += &format!("\n[safety]\nmargin = {:?}\ngamma = {:?}\n", f.margin, f.gamma);
        }
        if let Some(w) = &self.world {
            s += &world_toml(w);
        }
        if let Some(c) = &self.certificate {
            s += &certificate_toml(c);
        }
        s
    }
}

impl GainTwin<CertificateV5> {
    /// The record a version-4 or -5 twin describes, as a current one:
    /// its certificate checked as it was and then dropped (it bound that
    /// version's bytes, not the ones `pack` writes).
    pub fn record(&self) -> Result<ParsedTwin, GainsFileError> {
        match self.format_version {
            4 if self.world.is_some() => return Err(GainsFileError::NotInVersion4("world")),
            4 | 5 => {}
            v => return Err(GainsFileError::UnsupportedVersion(i64::from(v))),
        }
        let current: GainTwin = GainTwin {
            format_version: blob::VERSION,
            dimension: self.dimension,
            agents: self.agents,
            scenario: self.scenario.clone(),
            fitness: self.fitness,
            seed: self.seed,
            gains: self.gains,
            params: self.params,
            robot: self.robot,
            safety: self.safety,
            world: self.world,
            certificate: None,
        };
        let parsed = current.record()?;
        if let Some(c) = &self.certificate {
            Certificate::from(c.clone())
                .validate()
                .map_err(|e| GainsFileError::Twin(BlobError::Certificate(e)))?;
        }
        let dropped =
            self.certificate.as_ref().map(|_| Uncertified::OlderFormat { version: self.format_version });
        Ok(ParsedTwin { dropped, ..parsed })
    }
}

/// A `u64` as TOML: an integer, or a string of its digits above `i64::MAX`.
fn wide_toml(value: u64) -> String {
    if value > i64::MAX as u64 {
        format!("\"{value}\"")
    } else {
        value.to_string()
    }
}

/// An update rule as TOML.
fn update_toml(u: UpdateRule) -> String {
    match u {
        UpdateRule::Paper => "\"paper\"".to_owned(),
        UpdateRule::Symplectic(n) => format!("{{ symplectic = {n} }}"),
        UpdateRule::Exact => "\"exact\"".to_owned(),
    }
}

/// A disturbance model's keys as TOML.
fn disturbance_toml(d: &Disturbance) -> String {
    format!(
        "position-noise = {:?}\nvelocity-noise = {:?}\ndelay = {}\nloss = {:?}\n",
        d.position_noise, d.velocity_noise, d.delay, d.loss
    )
}

/// The `[world]` table and its disturbance.
fn world_toml(w: &World) -> String {
    let mut s = format!("\n[world]\ndt = {:?}\nupdate = {}\n", w.dt, update_toml(w.update));
    s += &match w.cooperation {
        Cooperation::Shared => "cooperation = \"shared\"\n".to_owned(),
        Cooperation::Braking => "cooperation = \"braking\"\n".to_owned(),
        Cooperation::BrakingWithAccelerations => "cooperation = \"braking-with-accelerations\"\n".to_owned(),
        Cooperation::Alone { neighbour_accel } => {
            format!("cooperation = {{ alone = {{ neighbour_accel = {neighbour_accel:?} }} }}\n")
        }
    };
    if let Some(sight) = w.sight {
        s += &format!("sight = {sight:?}\n");
    }
    s += "\n[world.disturbance]\n";
    s += &disturbance_toml(&w.disturbance);
    s
}

/// The `[certificate]` table, a `[[certificate.scenarios]]` table per
/// covered scenario, and the other sub-tables.
fn certificate_toml(c: &Certificate) -> String {
    let mut s = format!("\n[certificate]\nsubject = \"{}\"\n", c.subject);
    for part in &c.scenarios {
        s += &scenario_trials_toml(part);
    }
    let t = &c.conditions;
    let update = update_toml(t.update);
    let target = match t.target {
        TargetPull::Linear => "linear",
        TargetPull::Bounded => "bounded",
    };
    let start = match t.start {
        StartRule::Uniform => "uniform",
        StartRule::Apart => "apart",
    };
    s += &format!(
        "\n[certificate.conditions]\ndt = {:?}\nupdate = {update}\ntarget = \"{target}\"\nstart = \"{start}\"\n",
        t.dt
    );
    s += "\n[certificate.disturbance]\n";
    s += &disturbance_toml(&c.disturbance);
    s
}

/// One covered scenario's `[[certificate.scenarios]]` table and its facts.
fn scenario_trials_toml(c: &ScenarioTrials) -> String {
    let mut s = format!(
        "\n[[certificate.scenarios]]\nscenario = {}\nsteps = {}\ntrials = {}\nseed = {}\n\
         trials-with-contacts = {}\ntrials-with-obstacle-entries = {}\nworst-separation = {:?}\n",
        toml::Value::String(c.scenario.as_str().to_owned()),
        c.steps,
        c.trials,
        wide_toml(c.seed),
        c.trials_with_contacts,
        c.trials_with_obstacle_entries,
        c.worst_separation,
    );
    if let Some(clearance) = c.worst_clearance {
        s += &format!("worst-clearance = {clearance:?}\n");
    }
    let f = &c.scenario_facts;
    s += &format!(
        "\n[certificate.scenarios.scenario-facts]\nsteps = {}\ndt = {:?}\nobstacles = {}\n",
        f.steps, f.dt, f.obstacles
    );
    s
}

impl LegacyTwin {
    /// The record it describes, as a blob of its version reads: without
    /// its certificate (which binds no gains), and whether it had one.
    pub fn record(&self) -> Result<ParsedTwin, GainsFileError> {
        match self.format_version {
            1 if self.robot != RobotModel::PAPER => return Err(GainsFileError::NotInVersion1("robot")),
            1 if self.certificate.is_some() => return Err(GainsFileError::NotInVersion1("certificate")),
            1 | 2 if self.safety.is_some() => return Err(GainsFileError::NotInVersion2("safety")),
            1 | 2 if self.conditions.is_some() => return Err(GainsFileError::NotInVersion2("conditions")),
            1..=3 => {}
            v => return Err(GainsFileError::UnsupportedVersion(i64::from(v))),
        }
        if let Some(c) = &self.certificate {
            c.validate().map_err(|e| GainsFileError::Twin(BlobError::Certificate(e)))?;
        }
        if let Some(c) = &self.conditions {
            if self.certificate.is_none() {
                return Err(GainsFileError::Twin(BlobError::ConditionsWithoutCertificate));
            }
            c.validate().map_err(|e| GainsFileError::Twin(BlobError::Conditions(e)))?;
        }
        let twin: GainTwin = GainTwin {
            format_version: blob::VERSION,
            dimension: self.dimension,
            agents: self.agents,
            scenario: self.scenario.clone(),
            fitness: self.fitness,
            seed: self.seed,
            gains: self.gains,
            params: self.params,
            robot: self.robot,
            safety: self.safety,
            world: None,
            certificate: None,
        };
        let parsed = twin.record()?;
        let dropped =
            self.certificate.as_ref().map(|_| Uncertified::OlderFormat { version: self.format_version });
        Ok(ParsedTwin { dropped, ..parsed })
    }
}

/// Gains as read from `--gains`, with what a blob or twin says they are for.
#[derive(Clone, Debug, PartialEq)]
pub struct LoadedGains {
    /// The gains.
    pub gains: ValidGains,
    /// The flocking parameters, when the source is a blob or a twin.
    pub params: Option<ValidParams>,
    /// Flock size and dimension a blob or twin was tuned for.
    pub tuned_for: Option<(u32, u8)>,
    /// The robot a version-2 blob or twin was made for (a version-1 one says nothing).
    pub robot: Option<ValidRobot>,
    /// The blob or twin itself (what it was made and certified for).
    pub blob: Option<ValidBlob>,
}

impl From<&ValidBlob> for LoadedGains {
    fn from(valid: &ValidBlob) -> Self {
        let r = valid.record();
        Self {
            gains: valid.gains(),
            params: Some(valid.params()),
            tuned_for: Some((r.agents, r.dimension)),
            robot: (valid.version() >= 2).then(|| valid.robot()),
            blob: Some(valid.clone()),
        }
    }
}

/// Reads a twin from TOML text (what `pack` reads), of any format version.
pub fn parse_twin(text: &str) -> Result<ParsedTwin, GainsFileError> {
    let toml_error = |e: toml::de::Error| GainsFileError::Toml(e.to_string());
    let table: toml::Table = toml::from_str(text).map_err(toml_error)?;
    match table.get("format_version") {
        None => {}
        Some(toml::Value::Integer(v)) if (1..=3).contains(v) => {
            let twin: LegacyTwin = toml::from_str(text).map_err(toml_error)?;
            return twin.record();
        }
        Some(toml::Value::Integer(4 | 5)) => {
            let twin: GainTwin<CertificateV5> = toml::from_str(text).map_err(toml_error)?;
            return twin.record();
        }
        Some(toml::Value::Integer(v))
            if !(i64::from(blob::RECORD_VERSION)..=i64::from(blob::VERSION)).contains(v) =>
        {
            return Err(GainsFileError::UnsupportedVersion(*v));
        }
        Some(_) => {}
    }
    let covered = table.get("certificate").and_then(|c| c.get("scenarios")).and_then(toml::Value::as_array);
    if let Some(n) =
        covered.map(Vec::len).filter(|&n| n > flocktune_shared::certificate::MAX_COVERED_SCENARIOS)
    {
        return Err(GainsFileError::TooManyScenarios(n));
    }
    let twin: GainTwin = toml::from_str(text).map_err(toml_error)?;
    twin.record()
}

/// Reads a gains file's bytes: a blob or a signed blob (by its magic; the
/// signature is not checked), a twin (a TOML file with a `[gains]` table)
/// or the six gains as TOML keys.
pub fn parse_gains(bytes: &[u8]) -> Result<LoadedGains, GainsFileError> {
    use flocktune_firmware::deploy::trust::{self, TrustError};
    if bytes.starts_with(&trust::SIGNED_MAGIC) {
        let opened = trust::open(bytes, None).map_err(|e| match e {
            TrustError::Envelope(e) => GainsFileError::Envelope(e),
            TrustError::Blob(e) => GainsFileError::Blob(e),
            // Without keys, open refuses only for the envelope or the blob.
            _ => GainsFileError::Blob(BlobError::Malformed),
        })?;
        return Ok(LoadedGains::from(&opened.blob));
    }
    if bytes.starts_with(&blob::MAGIC) {
        let valid = blob::decode(bytes).map_err(GainsFileError::Blob)?;
        return Ok(LoadedGains::from(&valid));
    }
    let text = std::str::from_utf8(bytes).map_err(|_| GainsFileError::NotText)?;
    let table: toml::Table = toml::from_str(text).map_err(|e| GainsFileError::Toml(e.to_string()))?;
    if table.contains_key("gains") {
        return Ok(LoadedGains::from(&parse_twin(text)?.blob));
    }
    let gains: Gains = toml::from_str(text).map_err(|e| GainsFileError::Toml(e.to_string()))?;
    let gains = gains.validate().map_err(GainsFileError::Invalid)?;
    Ok(LoadedGains { gains, params: None, tuned_for: None, robot: None, blob: None })
}

impl GainSource {
    /// The gains of a file, whatever the flock size (`None` for `paper`,
    /// whose row depends on it).
    pub fn load_stored(&self) -> Result<Option<LoadedGains>, InputError> {
        match self {
            Self::Paper => Ok(None),
            Self::File(_) | Self::Values(_) => self.load(0).map(Some),
        }
    }

    /// The gains for a flock of `agents` robots.
    pub fn load(&self, agents: usize) -> Result<LoadedGains, InputError> {
        match self {
            Self::Paper => {
                let gains = u32::try_from(agents)
                    .ok()
                    .and_then(Gains::paper)
                    .and_then(|g| g.validate().ok())
                    .ok_or(InputError::NoTableRow { agents })?;
                Ok(LoadedGains { gains, params: None, tuned_for: None, robot: None, blob: None })
            }
            Self::File(path) => {
                let bytes = read_bounded(path, MAX_GAINS_BYTES)?;
                parse_gains(&bytes).map_err(|error| InputError::Gains { path: path.clone(), error })
            }
            Self::Values(gains) => {
                let gains = gains.validate().map_err(InputError::GivenGains)?;
                Ok(LoadedGains { gains, params: None, tuned_for: None, robot: None, blob: None })
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use flocktune_shared::certificate::{CertificateError, ScenarioFacts, SubjectDigest};
    use flocktune_shared::robot::{Disturbance, RobotError};

    fn record() -> GainRecord {
        GainRecord {
            dimension: 2,
            agents: 45,
            params: FlockParams::PAPER,
            gains: Gains::paper(45).unwrap(),
            scenario: heapless::String::try_from("paper-obstacles").unwrap(),
            fitness: 0.1,
            seed: 1,
            robot: RobotModel::PAPER,
            safety: None,
            world: None,
            certificate: None,
        }
    }

    fn part() -> ScenarioTrials {
        ScenarioTrials {
            scenario: heapless::String::try_from("paper-obstacles").unwrap(),
            scenario_facts: ScenarioFacts { steps: 400, dt: 0.02, obstacles: 2 },
            steps: 400,
            trials: 50,
            seed: 9,
            trials_with_contacts: 1,
            trials_with_obstacle_entries: 2,
            worst_separation: 0.75,
            worst_clearance: Some(-0.25),
        }
    }

    fn covering(parts: &[ScenarioTrials]) -> Certificate {
        Certificate {
            scenarios: heapless::Vec::from_slice(parts).unwrap(),
            conditions: TrialConditions {
                dt: 0.02,
                update: UpdateRule::Symplectic(10),
                target: TargetPull::Linear,
                start: StartRule::Apart,
            },
            disturbance: Disturbance { position_noise: 0.05, velocity_noise: 0.0, delay: 2, loss: 0.1 },
            subject: SubjectDigest([0; 16]),
        }
    }

    fn certificate() -> Certificate {
        covering(&[part()])
    }

    /// `r` with `c` bound to it.
    fn certified(r: GainRecord, c: Certificate) -> GainRecord {
        blob::certify(r, c)
    }

    #[test]
    fn each_format_reports_its_own_error() {
        // A plain file's own error, not the twin's "unknown field".
        let err = parse_gains(b"c1a = 1.0\nc2a = \"x\"\n").unwrap_err();
        assert!(
            matches!(&err, GainsFileError::Toml(m) if m.contains("c2a") && !m.contains("unknown field `c1a`")),
            "{err}"
        );
        // A twin the blob encoder would refuse is refused here too.
        let twin = GainTwin::of(&GainRecord { dimension: 5, ..record() });
        assert_eq!(
            parse_gains(twin.to_toml("x.blob").as_bytes()),
            Err(GainsFileError::Twin(BlobError::Dimension(5)))
        );
        let zero = GainTwin { dimension: 2, agents: 0, ..twin };
        assert_eq!(
            parse_gains(zero.to_toml("x.blob").as_bytes()),
            Err(GainsFileError::Twin(BlobError::NoAgents))
        );
        assert_eq!(parse_gains(&[0xff, 0xfe]), Err(GainsFileError::NotText));
        // A signed blob reads as the blob inside (its signature unchecked).
        let mut out = [0u8; flocktune_firmware::deploy::trust::MAX_SIGNED_LEN];
        let blob = {
            let mut b = [0u8; blob::MAX_BLOB_LEN];
            let n = blob::encode(&record(), &mut b).unwrap();
            b[..n].to_vec()
        };
        let key = crate::signing::SecretKey::from_seed(&[3; 32]);
        let fleet = flocktune_firmware::deploy::trust::FleetId::new("lab").unwrap();
        let n = flocktune_firmware::deploy::trust::seal(
            &blob,
            1,
            key.public().id(),
            fleet,
            |m| key.sign(m),
            &mut out,
        )
        .unwrap();
        assert_eq!(parse_gains(&out[..n]), parse_gains(&blob));
        assert!(matches!(
            parse_gains(&out[..n - 1]),
            Err(GainsFileError::Envelope(flocktune_firmware::deploy::trust::EnvelopeError::Truncated { .. }))
        ));
    }

    #[test]
    fn robot_safety_and_certificate_tables_read_back_as_written() {
        let limited =
            RobotModel { radius: 0.25, max_speed: None, max_accel: Some(12.5), actuator_lag: Some(0.02) };
        let filtered = GainRecord { robot: limited, safety: Some(SafetySettings::DEFAULT), ..record() };
        for r in [
            record(),
            certified(GainRecord { robot: limited, ..record() }, certificate()),
            certified(filtered.clone(), covering(&[ScenarioTrials { worst_clearance: Some(0.3), ..part() }])),
            // The exact motion's update rule.
            certified(
                filtered.clone(),
                Certificate {
                    conditions: TrialConditions { update: UpdateRule::Exact, ..certificate().conditions },
                    ..certificate()
                },
            ),
            // Sampled barriers, neighbours not counted on, kept within sight.
            certified(
                GainRecord {
                    world: Some(World {
                        dt: certificate().conditions.dt,
                        update: certificate().conditions.update,
                        disturbance: certificate().disturbance,
                        cooperation: Cooperation::Alone { neighbour_accel: 2.5 },
                        sight: Some(7.8),
                    }),
                    ..filtered.clone()
                },
                certificate(),
            ),
            certified(
                GainRecord {
                    world: Some(World {
                        dt: certificate().conditions.dt,
                        update: certificate().conditions.update,
                        disturbance: certificate().disturbance,
                        cooperation: Cooperation::Shared,
                        sight: None,
                    }),
                    ..filtered.clone()
                },
                certificate(),
            ),
            // Seeds beyond TOML's largest integer, written as strings.
            certified(
                GainRecord { seed: u64::MAX, ..record() },
                covering(&[ScenarioTrials { seed: u64::MAX - 1, ..part() }]),
            ),
        ] {
            let text = GainTwin::of(&r).to_toml("x.blob");
            assert!(text.contains("[robot]\nradius = "), "{text}");
            assert_eq!(text.contains("[certificate]"), r.certificate.is_some(), "{text}");
            let back = parse_twin(&text).unwrap_or_else(|e| panic!("{e}\n{text}"));
            assert_eq!((back.blob.record(), back.dropped), (&r, None), "{text}");
            assert_eq!(back.blob.version(), blob::written_version(&r));
            if r.certificate.is_some() {
                assert!(matches!(back.blob.verification(), blob::Verification::Unsafe(_)), "{text}");
            }
        }
        let big =
            GainTwin::of(&certified(GainRecord { seed: u64::MAX, ..record() }, certificate())).to_toml("x");
        assert!(big.contains("seed = \"18446744073709551615\"\n"), "{big}");
        let text = GainTwin::of(&GainRecord { robot: limited, ..record() }).to_toml("x.blob");
        assert!(
            text.contains("max-accel = 12.5\nactuator-lag = 0.02\n") && !text.contains("max-speed"),
            "{text}"
        );
        let text = GainTwin::of(&certified(filtered, certificate())).to_toml("x.blob");
        assert!(
            text.contains("[certificate.conditions]\ndt = 0.02\nupdate = { symplectic = 10 }\n"),
            "{text}"
        );
        assert!(text.contains("[safety]\nmargin = 0.2\ngamma = 1.0\n"), "{text}");
    }

    #[test]
    fn a_braking_check_world_reads_back_as_written() {
        let limited = RobotModel { max_accel: Some(100.0), actuator_lag: Some(0.05), ..RobotModel::PAPER };
        let exact = Certificate {
            conditions: TrialConditions { update: UpdateRule::Exact, ..certificate().conditions },
            ..certificate()
        };
        let world = World {
            dt: exact.conditions.dt,
            update: UpdateRule::Exact,
            disturbance: exact.disturbance,
            cooperation: Cooperation::Braking,
            sight: Some(7.8),
        };
        let r = certified(
            GainRecord {
                robot: limited,
                safety: Some(SafetySettings::DEFAULT),
                world: Some(world),
                ..record()
            },
            exact.clone(),
        );
        let text = GainTwin::of(&r).to_toml("x.blob");
        assert!(text.contains("cooperation = \"braking\"\n"), "{text}");
        // Of the version its blob is written in.
        assert!(
            text.starts_with("format_version = 7\n") || text.contains("\nformat_version = 7\n"),
            "{text}"
        );
        let back = parse_twin(&text).unwrap_or_else(|e| panic!("{e}\n{text}"));
        assert_eq!((back.blob.record(), back.dropped), (&r, None), "{text}");
        // With the accelerations sent (rule S15).
        let sent = World { cooperation: Cooperation::BrakingWithAccelerations, ..world };
        let r = certified(GainRecord { world: Some(sent), certificate: None, ..r }, exact);
        let text = GainTwin::of(&r).to_toml("x.blob");
        assert!(text.contains("cooperation = \"braking-with-accelerations\"\n"), "{text}");
        let back = parse_twin(&text).unwrap_or_else(|e| panic!("{e}\n{text}"));
        assert_eq!((back.blob.record(), back.blob.version()), (&r, 7), "{text}");
    }

    #[test]
    fn a_certificate_of_two_scenarios_reads_back_as_written() {
        let free = ScenarioTrials {
            scenario: heapless::String::try_from("paper-free").unwrap(),
            scenario_facts: ScenarioFacts { obstacles: 0, ..part().scenario_facts },
            worst_clearance: None,
            seed: 10,
            ..part()
        };
        let r = certified(
            GainRecord { scenario: heapless::String::try_from("paper-free").unwrap(), ..record() },
            covering(&[free, part()]),
        );
        let text = GainTwin::of(&r).to_toml("x.blob");
        assert_eq!(text.matches("[[certificate.scenarios]]").count(), 2, "{text}");
        let back = parse_twin(&text).unwrap_or_else(|e| panic!("{e}\n{text}"));
        assert_eq!((back.blob.record(), back.dropped), (&r, None), "{text}");
        // Three scenarios are more than a certificate covers, said so.
        let three = text.replacen(
            "[[certificate.scenarios]]",
            "[[certificate.scenarios]]\nscenario = \"x\"\n\n[[certificate.scenarios]]",
            1,
        );
        assert_eq!(parse_twin(&three), Err(GainsFileError::TooManyScenarios(3)));
        // The same scenario twice is refused as the blob's defect.
        let twice = certified(record(), covering(&[part(), part()]));
        let text = GainTwin::of(&twice).to_toml("x.blob");
        assert_eq!(
            parse_twin(&text),
            Err(GainsFileError::Twin(BlobError::Certificate(CertificateError::RepeatedScenario)))
        );
    }

    #[test]
    fn an_edited_twin_packs_unverified_and_says_why() {
        let r = certified(
            record(),
            covering(&[ScenarioTrials {
                trials_with_contacts: 0,
                trials_with_obstacle_entries: 0,
                worst_clearance: Some(0.6),
                worst_separation: 1.0,
                ..part()
            }]),
        );
        let text = GainTwin::of(&r).to_toml("x.blob");
        let back = parse_twin(&text).unwrap();
        assert!(matches!(back.blob.verification(), blob::Verification::Certified(_)));
        // c1a edited: the certificate no longer binds the gains.
        let c1a = format!("c1a = {:?}\n", r.gains.c1a);
        assert!(text.contains(&c1a), "{text}");
        let edited = text.replace(&c1a, "c1a = 5000.0\n");
        let back = parse_twin(&edited).unwrap();
        assert_eq!(back.dropped, Some(Uncertified::Mismatch));
        assert_eq!(back.blob.record().certificate, None);
        assert_eq!(back.blob.record().gains.c1a, 5000.0);
        assert_eq!(back.blob.verification(), blob::Verification::Unverified(Uncertified::NoCertificate));
        // So does an edited count in the certificate itself.
        let edited = text.replace("trials = 50\n", "trials = 500\n");
        assert_eq!(parse_twin(&edited).unwrap().dropped, Some(Uncertified::Mismatch));
    }

    #[test]
    fn twins_are_checked_as_blobs_are() {
        let base = GainTwin::of(&record()).to_toml("x.blob");
        // Without [robot]: the paper's robot; without [certificate]: unverified.
        let plain = base.split("\n[robot]").next().unwrap().to_owned();
        let valid = parse_twin(&plain).unwrap().blob;
        assert_eq!(valid.record(), &record());
        assert_eq!(valid.verification(), blob::Verification::Unverified(Uncertified::NoCertificate));
        // Each table's defects, with the blob's errors.
        let bad_robot = format!("{plain}\n[robot]\nmax-speed = -1.0\n");
        assert_eq!(parse_twin(&bad_robot), Err(GainsFileError::Twin(BlobError::Robot(RobotError::MaxSpeed))));
        let cert = GainTwin::of(&certified(record(), certificate())).to_toml("x.blob");
        let zero_trials = cert.replace("trials = 50\n", "trials = 0\n");
        assert_eq!(
            parse_twin(&zero_trials),
            Err(GainsFileError::Twin(BlobError::Certificate(CertificateError::NoTrials)))
        );
        let unknown = cert.replace("steps = 400\ntrials", "steps = 400\nsafe = true\ntrials");
        assert_ne!(unknown, cert);
        assert!(
            matches!(parse_twin(&unknown), Err(GainsFileError::Toml(m)) if m.contains("safe")),
            "{unknown}"
        );
        let missing = cert.replace("subject = ", "subjects = ");
        assert!(matches!(parse_twin(&missing), Err(GainsFileError::Toml(m)) if m.contains("subject")));
        let bad_digest = cert.replace("subject = \"", "subject = \"zz");
        assert!(matches!(parse_twin(&bad_digest), Err(GainsFileError::Toml(m)) if m.contains("hexadecimal")));
        let negative = plain.replace("seed = 1\n", "seed = -1\n");
        assert!(matches!(parse_twin(&negative), Err(GainsFileError::Toml(_))));
        // Versions: 1 to 5 read as their blobs did, 6 and 7 alike (7 is
        // what a record naming the braking check is written in), 8 is refused.
        let v7 = plain.replace("format_version = 6", "format_version = 7");
        assert_eq!(parse_twin(&v7).map(|v| v.blob.record().clone()), Ok(record()));
        let v8 = plain.replace("format_version = 6", "format_version = 8");
        assert_eq!(parse_twin(&v8), Err(GainsFileError::UnsupportedVersion(8)));
        // A version-4 or -5 twin: its one-scenario certificate bound that
        // version's bytes, and is dropped (a defect in it is still refused).
        let v5_certificate = "\n[certificate]\nscenario = \"paper-obstacles\"\nsteps = 400\ntrials = 50\nseed = 9\n\
                              trials-with-contacts = 1\ntrials-with-obstacle-entries = 2\nworst-separation = 0.75\n\
                              worst-clearance = -0.25\nsubject = \"00000000000000000000000000000000\"\n\n\
                              [certificate.scenario-facts]\nsteps = 400\ndt = 0.02\nobstacles = 2\n\n\
                              [certificate.conditions]\ndt = 0.02\nupdate = \"paper\"\ntarget = \"linear\"\n\
                              start = \"apart\"\n\n[certificate.disturbance]\nposition-noise = 0.0\n\
                              velocity-noise = 0.0\ndelay = 0\nloss = 0.0\n";
        for version in [4, 5] {
            let old = format!(
                "{}{v5_certificate}",
                plain.replace("format_version = 6", &format!("format_version = {version}"))
            );
            let back = parse_twin(&old).unwrap_or_else(|e| panic!("{e}\n{old}"));
            assert_eq!(back.dropped, Some(Uncertified::OlderFormat { version }));
            assert_eq!(back.blob.record(), &record());
            let zero = old.replace("trials = 50\n", "trials = 0\n");
            assert_eq!(
                parse_twin(&zero),
                Err(GainsFileError::Twin(BlobError::Certificate(CertificateError::NoTrials)))
            );
        }
        let v4_world = format!(
            "{}\n[world]\ndt = 0.02\nupdate = \"exact\"\ncooperation = \"shared\"\n\n[world.disturbance]\n",
            plain.replace("format_version = 6", "format_version = 4")
        );
        assert_eq!(parse_twin(&v4_world), Err(GainsFileError::NotInVersion4("world")));
        // In version 5, a world without a filter is the blob's error.
        assert_eq!(
            parse_twin(&v4_world.replace("format_version = 4", "format_version = 5")),
            Err(GainsFileError::Twin(BlobError::WorldWithoutFilter))
        );
        let v1 = plain.replace("format_version = 6", "format_version = 1");
        assert_eq!(parse_twin(&v1).map(|v| v.blob.record().clone()), Ok(record()));
        let v1_robot = format!("{v1}\n[robot]\nradius = 1.0\n");
        assert_eq!(parse_twin(&v1_robot), Err(GainsFileError::NotInVersion1("robot")));
    }

    #[test]
    fn an_older_twin_packs_without_its_certificate_and_says_why() {
        // A version-3 twin as flocktune wrote it: [certificate] without
        // facts, conditions or subject, and [conditions] beside it.
        let v3 = "format_version = 3\ndimension = 2\nagents = 45\nscenario = \"paper-free\"\nseed = 1\n\n\
                  [gains]\nc1a = 572.6314\nc2a = 8.957812\nc1b = 1.0943838\nc2b = 1192.9275\nc1t = 64.534775\nc2t = 19.58864\n\n\
                  [robot]\nradius = 0.5\n\n[certificate]\nscenario = \"paper-free\"\nsteps = 400\ntrials = 100\n\
                  seed = 2495942632286935196\ntrials-with-contacts = 0\ntrials-with-obstacle-entries = 0\n\
                  worst-separation = 1.0238329\n\n[certificate.disturbance]\nposition-noise = 0.0\n\
                  velocity-noise = 0.0\ndelay = 0\nloss = 0.0\n\n[conditions]\ndt = 0.02\nupdate = \"paper\"\n\
                  target = \"linear\"\nstart = \"apart\"\n";
        let back = parse_twin(v3).unwrap();
        assert_eq!(back.dropped, Some(Uncertified::OlderFormat { version: 3 }));
        assert_eq!(back.blob.record().certificate, None);
        assert_eq!(back.blob.record().gains.c1a, 572.6314);
        let v2 = v3.replace("format_version = 3", "format_version = 2");
        assert_eq!(parse_twin(&v2), Err(GainsFileError::NotInVersion2("conditions")));
        let v1 = v3.replace("format_version = 3", "format_version = 1");
        assert_eq!(parse_twin(&v1), Err(GainsFileError::NotInVersion1("certificate")));
    }
}
