//! What `flocktune flash`, `sign` and `update` let through: the robot's own
//! certificate policy (`flocktune_firmware::deploy::policy`, the one rule
//! the image applies too), and what only the host can check before it
//! writes: that the gains were made for the robot being flashed, that the
//! image runs what they ask for, and that they do not roll its gains back.

use super::elf::Image;
use super::ImageError;
use flocktune_firmware::deploy::blob::ValidBlob;
use flocktune_firmware::deploy::policy::GainPolicy;
use flocktune_shared::risk::RiskBound;
use flocktune_shared::robot::ValidRobot;
use flocktune_shared::verdict::Uncertified;
use std::fmt;

/// A field of a robot model, as a [`FlashRefusal`] names it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RobotField {
    /// `radius`.
    Radius,
    /// `max-speed`.
    MaxSpeed,
    /// `max-accel`.
    MaxAccel,
    /// `actuator-lag`.
    ActuatorLag,
}

impl RobotField {
    /// The field's name, as in a scenario's `[robot]` table and the robot flags.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Radius => "radius",
            Self::MaxSpeed => "max-speed",
            Self::MaxAccel => "max-accel",
            Self::ActuatorLag => "actuator-lag",
        }
    }
}

/// Why a valid blob is not written.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum FlashRefusal {
    /// The gains are not certified under the certificate policy.
    Uncertified(Uncertified),
    /// The blob asks for the safety filter, and the image does not run it.
    SafetyFilterNotInImage,
    /// The blob's filter runs sampled barriers that images cannot run
    /// (`flocktune_firmware::deploy::build::unrunnable_barriers`: why).
    BarriersNotOnImages(&'static str),
    /// The blob is for a flock of a dimension the image was built without.
    DimensionNotInImage {
        /// The blob's dimension.
        dimension: u8,
    },
    /// The blob was made for a robot model other than the one being flashed.
    RobotMismatch {
        /// The field that differs.
        field: RobotField,
        /// Its value in the blob (none: no limit).
        blob: Option<f32>,
        /// Its value for the robot being flashed.
        robot: Option<f32>,
    },
    /// The certificate bounds the risk of a run above the largest
    /// `--max-risk` takes (rule V4); no flag overrides it.
    RiskAbove {
        /// The certificate's bound.
        bound: RiskBound,
        /// The largest allowed.
        max: RiskBound,
    },
    /// The blob's sequence number is below that of the gains the image runs.
    Rollback {
        /// The running gains' sequence number.
        running: u32,
        /// The blob's.
        offered: u32,
    },
}

impl fmt::Display for FlashRefusal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::Uncertified(why) => why.fmt(f),
            Self::SafetyFilterNotInImage => f.write_str(
                "gains that ask for the safety filter, which this firmware image does not run: \
                 without it the certificate does not hold",
            ),
            Self::BarriersNotOnImages(why) => write!(f, "{why}; the robot would answer no gains"),
            Self::DimensionNotInImage { dimension } => write!(
                f,
                "gains for a {dimension}-D flock, and this firmware image serves {}-D flocks only",
                if dimension == 2 { 3 } else { 2 }
            ),
            Self::RobotMismatch { field, blob, robot } => {
                let value = |v: Option<f32>| v.map_or_else(|| "none".to_owned(), |v| v.to_string());
                write!(
                    f,
                    "the blob was made for a robot with {name} {}, but the robot being flashed has {name} {}",
                    value(blob),
                    value(robot),
                    name = field.name()
                )
            }
            Self::RiskAbove { bound, max } => write!(
                f,
                "the certificate bounds the risk of a contact or obstacle entry per run at {} (95 % confidence), \
                 above the {} --max-risk allows",
                bound.precise(),
                max.precise()
            ),
            Self::Rollback { running, offered } => write!(
                f,
                "a rollback: the image runs gains of sequence {running}, and these are sequence {offered}"
            ),
        }
    }
}

impl std::error::Error for FlashRefusal {}

impl FlashRefusal {
    /// The flag that writes the blob anyway, if any: `--allow-unverified`
    /// for gains that are not certified, not for this robot or ask for a
    /// filter the image lacks; `--allow-rollback` for a lower sequence; none
    /// for a dimension the image leaves out (it would answer every frame
    /// `BadDimension`).
    pub fn override_flag(&self) -> Option<&'static str> {
        match self {
            Self::DimensionNotInImage { .. } | Self::RiskAbove { .. } | Self::BarriersNotOnImages(_) => None,
            Self::Rollback { .. } => Some("--allow-rollback"),
            _ => Some("--allow-unverified"),
        }
    }
}

/// Writes `refusals`, each after the first after "; and ".
pub(crate) fn write_refusals(f: &mut fmt::Formatter<'_>, refusals: &[FlashRefusal]) -> fmt::Result {
    for (i, r) in refusals.iter().enumerate() {
        if i > 0 {
            f.write_str("; and ")?;
        }
        fmt::Display::fmt(r, f)?;
    }
    Ok(())
}

/// What of `blob` `image` cannot run, as its boot refuses it (`flash`
/// and `update` refuse it first): gains of a dimension it does not serve
/// (first, where so), a safety filter it is built without, sampled
/// barriers robots on images cannot keep.
pub fn unrunnable(image: &Image, blob: &ValidBlob) -> Vec<FlashRefusal> {
    let record = blob.record();
    let mut out = Vec::new();
    if !image.serves_dimension(record.dimension) {
        out.push(FlashRefusal::DimensionNotInImage { dimension: record.dimension });
    }
    if record.safety.is_some() && !image.runs_safety_filter() {
        out.push(FlashRefusal::SafetyFilterNotInImage);
    }
    if let Some(why) = flocktune_firmware::deploy::build::unrunnable_barriers(
        record.world.as_ref(),
        image.takes_sent_accelerations(),
    ) {
        out.push(FlashRefusal::BarriersNotOnImages(why));
    }
    out
}

/// Every reason to refuse `blob` for `robot` under `policy`: its verdict
/// first (unverified, unsafe, weak or impossible), then each field of the
/// robot model that differs from the blob's, in the model's order. Empty:
/// the blob fits.
pub fn refusals(blob: &ValidBlob, robot: ValidRobot, policy: &GainPolicy) -> Vec<FlashRefusal> {
    let mut out: Vec<FlashRefusal> =
        policy.judge(blob).err().map(FlashRefusal::Uncertified).into_iter().collect();
    let (a, b) = (blob.robot(), robot);
    let (a, b) = (a.get(), b.get());
    for (field, blob, robot) in [
        (RobotField::Radius, Some(a.radius), Some(b.radius)),
        (RobotField::MaxSpeed, a.max_speed, b.max_speed),
        (RobotField::MaxAccel, a.max_accel, b.max_accel),
        (RobotField::ActuatorLag, a.actuator_lag, b.actuator_lag),
    ] {
        if blob != robot {
            out.push(FlashRefusal::RobotMismatch { field, blob, robot });
        }
    }
    out
}

/// What the host lets through beyond the robot's own checks.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct FlashPolicy {
    /// Write unverified and unsafe gains, gains made for another robot and
    /// gains asking for a filter the image lacks, instead of refusing them
    /// (`--allow-unverified`).
    pub allow_unverified: bool,
    /// Write gains of a lower sequence number than the image runs (`--allow-rollback`).
    pub allow_rollback: bool,
    /// Refuse gains whose certificate bounds the risk of a run above this
    /// (rule V4, `--max-risk`), beyond the image's own policy.
    pub max_risk: Option<RiskBound>,
}

impl FlashPolicy {
    /// Refuses everything the checks refuse.
    pub const STRICT: Self = Self { allow_unverified: false, allow_rollback: false, max_risk: None };

    /// The refusals it overrides, or [`ImageError::Refused`] with every
    /// reason when it does not override them all.
    pub fn decide(&self, refusals: Vec<FlashRefusal>) -> Result<Vec<FlashRefusal>, ImageError> {
        let overridden = |r: &FlashRefusal| match r.override_flag() {
            Some("--allow-unverified") => self.allow_unverified,
            Some("--allow-rollback") => self.allow_rollback,
            _ => false,
        };
        if refusals.iter().all(overridden) {
            Ok(refusals)
        } else {
            Err(ImageError::Refused(refusals))
        }
    }

    /// Holds `blob` (with the signer's `sequence`, if signed) for `robot` to
    /// the checks of writing it into `image`: the image's certificate
    /// policy, the robot model, the dimension and filter the image runs,
    /// and no rollback of the gains of sequence `running` the image ran
    /// before. The refusals overridden.
    pub fn apply(
        &self,
        image: &Image,
        blob: &ValidBlob,
        sequence: Option<u32>,
        robot: ValidRobot,
        running: Option<u32>,
    ) -> Result<Vec<FlashRefusal>, ImageError> {
        let unrunnable = unrunnable(image, blob);
        // Gains of a dimension the image does not serve: that alone.
        if let Some(r @ FlashRefusal::DimensionNotInImage { .. }) = unrunnable.first() {
            return Err(ImageError::Refused(vec![*r]));
        }
        let mut all = refusals(blob, robot, &image.policy()?);
        // Rule V4, the host's own limit beyond the image's policy (which
        // a robot does not apply: its images carry no bound's general
        // case), on any certificate; gains without one are refused anyway.
        if let Some(max) = self.max_risk {
            let bound =
                blob.verification().certificate().and_then(|c| c.risk_bound()).unwrap_or(RiskBound::CERTAIN);
            if bound > max {
                all.push(FlashRefusal::RiskAbove { bound, max });
            }
        }
        all.extend(unrunnable);
        if let (Some(running), Some(offered)) = (running, sequence) {
            if offered < running {
                all.push(FlashRefusal::Rollback { running, offered });
            }
        }
        self.decide(all)
    }
}
