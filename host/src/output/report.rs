//! `report.md`: what a run was, what it measured, its figures, and where it
//! agrees or disagrees with the paper's claims.

use crate::metrics::Thresholds;
use crate::output::figures::RunFigures;
use crate::output::rundata::RunData;
use flocktune_shared::scenario::{Obstacle, TargetPath};
use flocktune_shared::Gains;
use std::fmt::Write as _;
use std::path::Path;

/// One of the paper's claims, checked against a run.
#[derive(Clone, Debug, PartialEq)]
pub struct Claim {
    /// The claim, in the paper's terms.
    pub claim: &'static str,
    /// Whether the run agrees with it (`None`: the run cannot tell, for it
    /// stopped when its state diverged).
    pub agrees: Option<bool>,
    /// What was measured.
    pub measured: String,
}

/// Checks a run against the paper's claims for its scenario: the CoM
/// reaches the target (within Theta2 of it at the last step), no two robots
/// collide, every robot avoids the obstacles (if any), and the flock ends as
/// one connected alpha-lattice.
pub fn claims(run: &RunData) -> Vec<Claim> {
    let s = &run.summary;
    // A run that diverged stopped early: what it did not reach it cannot show.
    let judged = |agrees: bool| if s.diverged_at_step.is_some() && agrees { None } else { Some(agrees) };
    let theta2 = Thresholds::default().com_distance;
    let final_error = run.metrics.last().map_or(f64::NAN, |m| m.com_error);
    let mut out = vec![
        Claim {
            claim: "the flock's centre of mass tracks the moving target",
            agrees: judged(final_error <= theta2),
            measured: format!(
                "CoM error {:.3} at k = 0, {final_error:.3} at the last step (the GA's acceptance bound Theta2 is {theta2})",
                run.metrics[0].com_error
            ),
        },
        Claim {
            claim: "no two robots collide",
            agrees: judged(s.collisions == 0),
            measured: format!(
                "{} pairs came closer than 2 x robot radius = {} ({} of them already at the start); smallest distance {}",
                s.collisions,
                2.0 * s.robot_radius,
                s.collisions_at_start,
                s.min_pair_distance.map_or("(no pair within r)".into(), |d| format!("{d:.4}"))
            ),
        },
    ];
    if !run.scenario.obstacles.is_empty() {
        out.push(Claim {
            claim: "every robot avoids the obstacles",
            agrees: judged(s.robots_hit_obstacles == 0),
            measured: format!(
                "{} of {} robots touched or entered an obstacle ({} of them at the start); smallest clearance {}",
                s.robots_hit_obstacles,
                s.agents,
                s.robots_started_in_obstacles,
                s.min_obstacle_clearance.map_or("-".into(), |c| format!("{c:.4}"))
            ),
        });
    }
    out.push(Claim {
        claim: "the robots form one connected alpha-lattice",
        agrees: judged(s.final_components == 1),
        measured: format!(
            "{} component(s) of the r-disk graph at the last step (most at any step: {})",
            s.final_components, s.max_components
        ),
    });
    if let Some(k) = s.diverged_at_step {
        out.push(Claim {
            claim: "the closed loop stays bounded",
            agrees: Some(false),
            measured: format!(
                "the state became non-finite or left the world (beyond {:e}) at step {k}; the run stopped there, \
                 so the claims above are not judged",
                crate::limits::MAX_WORLD
            ),
        });
    }
    out
}

fn gains_row(label: &str, g: &Gains) -> String {
    format!(
        "| {label} | {:.5} | {:.5} | {:.5} | {:.5} | {:.5} | {:.5} |\n",
        g.c1a, g.c2a, g.c1b, g.c2b, g.c1t, g.c2t
    )
}

/// The gains table: the run's and, where the paper has a row for the flock
/// size, Table I's beside them.
pub fn gains_table(gains: &Gains, agents: usize) -> String {
    let mut t =
        String::from("| gains | c1α | c2α | c1β | c2β | c1t | c2t |\n|---|---|---|---|---|---|---|\n");
    t.push_str(&gains_row("this run", gains));
    match u32::try_from(agents).ok().and_then(Gains::paper) {
        Some(paper) => {
            t.push_str(&gains_row(&format!("Table I, {agents} robots"), &paper));
            if &paper == gains {
                t.push_str("\nThese are the paper's Table I gains.\n");
            }
        }
        None => {
            let _ = writeln!(t, "\nTable I has no row for {agents} robots.");
        }
    }
    t
}

/// `(x, y)` or `(x, y, z)`.
fn coords(v: &[f32]) -> String {
    format!("({})", v.iter().map(|c| c.to_string()).collect::<Vec<_>>().join(", "))
}

fn describe_target(t: &TargetPath) -> String {
    let p = coords;
    match t {
        TargetPath::Sine { origin, speed, amplitude, omega } => {
            format!("sine from {}, speed {speed}, amplitude {amplitude}, omega {omega}", p(origin))
        }
        TargetPath::Line { start, velocity } => format!("line from {} at velocity {}", p(start), p(velocity)),
        TargetPath::Circle { centre, radius, omega, phase } => {
            format!("circle about {}, radius {radius}, omega {omega}, phase {phase}", p(centre))
        }
        TargetPath::Waypoints { points, speed } => format!("{} waypoints at speed {speed}", points.len()),
    }
}

fn describe_obstacle(o: &Obstacle) -> String {
    let p = coords;
    match o {
        Obstacle::Sphere { centre, radius } => format!("sphere at {}, radius {radius}", p(centre)),
        Obstacle::Wall { point, normal } => format!("wall through {}, normal {}", p(point), p(normal)),
    }
}

/// The body of a run's report, its headings at `level` (2: `##`), figures
/// linked relative to `from` (the folder the report is written in).
pub fn run_section(run: &RunData, figures: &RunFigures, level: usize, from: &Path) -> String {
    let h = "#".repeat(level);
    let mut r = String::new();
    r.push_str(&scenario_section(run, &h));
    r.push_str(&warnings_section(run, &h));
    r.push_str(&parameters_section(run, &h));
    let _ = writeln!(r, "{h} Gains\n\n{}", gains_table(&run.summary.gains, run.summary.agents));
    r.push_str(&measured_section(run, &h));
    r.push_str(&figures_section(figures, &h, from));
    let _ = writeln!(r, "{h} Against the paper's claims\n\n{}", claims_markdown(run));
    r
}

/// What was simulated.
fn scenario_section(run: &RunData, h: &str) -> String {
    let (s, sc) = (&run.summary, &run.scenario);
    let mut r = format!(
        "{h} Scenario\n\n`{}`, {}-D, {} robots, {} steps of dt = {}, integrator `{}`{}, target term `{}`, seed {}.\n\n",
        s.scenario,
        s.dimension,
        s.agents,
        s.steps,
        s.dt,
        s.integrator.name(),
        if s.substeps > 1 { format!(" ({} sub-steps)", s.substeps) } else { String::new() },
        s.target_term.name(),
        s.seed
    );
    let _ = writeln!(r, "- target: {}", describe_target(&sc.target));
    if sc.obstacles.is_empty() {
        let _ = writeln!(r, "- no obstacles");
    }
    for o in &sc.obstacles {
        let _ = writeln!(r, "- obstacle: {}", describe_obstacle(o));
    }
    r.push('\n');
    r
}

/// Everything that makes the run untrustworthy or unsafe, if anything does.
fn warnings_section(run: &RunData, h: &str) -> String {
    if run.summary.warnings.is_empty() {
        return String::new();
    }
    let mut r = format!("{h} Warnings\n\n");
    for w in &run.summary.warnings {
        let _ = writeln!(r, "- **{w}**.");
    }
    r.push('\n');
    r
}

/// The flocking parameters and the robot radius; the robot's limits, its
/// sensing disturbances, the safety filter and the time spent saturated
/// where they depart from the paper's ideal world.
fn parameters_section(run: &RunData, h: &str) -> String {
    let pr = &run.scenario.params;
    let mut t = format!(
        "{h} Parameters\n\n| d | r | ε | a | b | h_α | h_β | d' | r' | robot radius |\n|---|---|---|---|---|---|---|---|---|---|\n\
         | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n\n",
        pr.d, pr.r, pr.eps, pr.a, pr.b, pr.h_alpha, pr.h_beta, pr.d_obs, pr.r_obs, run.summary.robot_radius
    );
    let s = &run.summary;
    let ideal = s.robot == flocktune_shared::RobotModel::PAPER
        && s.disturbance == flocktune_shared::Disturbance::NONE
        && s.safety.is_none();
    if !ideal {
        let (r, d) = (&s.robot, &s.disturbance);
        let limit = |x: Option<f32>| x.map_or("none".to_owned(), |v| v.to_string());
        let _ = write!(
            t,
            "Not the paper's ideal world (docs/robot-model.md): max speed {}, max acceleration {}, actuator lag {}; \
             position noise {}, velocity noise {}, delay {} periods, loss {}; safety filter {}. \
             Robots were at their limits in {:.1} % of the robot-steps",
            limit(r.max_speed),
            limit(r.max_accel),
            limit(r.actuator_lag),
            d.position_noise,
            d.velocity_noise,
            d.delay,
            d.loss,
            s.safety.map_or("off".to_owned(), |f| format!("on (margin {}, gamma {})", f.margin, f.gamma)),
            100.0 * s.saturated_fraction
        );
        if s.safety.is_some() {
            let _ = write!(
                t,
                "; the filter changed {} commands and found no safe one for {}",
                s.safety_modified, s.safety_infeasible
            );
        }
        t += ".\n\n";
    }
    if let Some(f) = &s.faults {
        let _ = write!(
            t,
            "Robots failed (docs/robot-model.md, rules F1 to F4): {} died ({}), {} ran no safety filter; \
             of the pairs in contact, {} had a live robot in the contact and {} a robot without filter.\n\n",
            f.robots_dead,
            if f.silent { "silent" } else { "still broadcasting" },
            f.robots_unfiltered,
            f.contacts_with_live_robot,
            f.contacts_with_unfiltered_robot
        );
    }
    t
}

/// The measured figures, as a table.
fn measured_section(run: &RunData, h: &str) -> String {
    let s = &run.summary;
    let final_error = run.metrics.last().map_or(f64::NAN, |m| m.com_error);
    let mut r = format!("{h} Measured\n\n| metric | value |\n|---|---|\n");
    let _ = writeln!(r, "| cost F (equation 7) | {} |", s.cost_shown());
    let _ = writeln!(
        r,
        "| CoM error at k = 0 / last step | {:.4} / {final_error:.4} |",
        run.metrics[0].com_error
    );
    let _ = writeln!(
        r,
        "| smallest pair distance | {} |",
        s.min_pair_distance.map_or("no pair within r".into(), |d| format!("{d:.4}"))
    );
    let _ = writeln!(
        r,
        "| colliding pairs (all / after the start) | {} / {} |",
        s.collisions, s.collisions_after_start
    );
    if let Some(c) = s.min_obstacle_clearance {
        let _ = writeln!(r, "| smallest obstacle clearance | {c:.4} |");
        let _ =
            writeln!(r, "| robots that touched an obstacle | {} of {} |", s.robots_hit_obstacles, s.agents);
    }
    let _ = writeln!(
        r,
        "| r-disk components, last step / most | {} / {} |",
        s.final_components, s.max_components
    );
    if let Some(v) = s.final_formation_variance {
        let _ = writeln!(r, "| formation variance Tcf, last step | {v:.4} |");
    }
    let _ = writeln!(
        r,
        "| neighbours / obstacles dropped (buffer full) | {} / {} |",
        s.dropped_neighbours, s.dropped_obstacles
    );
    let _ = writeln!(
        r,
        "| controller outputs zeroed (non-finite input or overflow) | {} |",
        s.non_finite_controls
    );
    r
}

/// The figures, linked relative to `from`.
fn figures_section(figures: &RunFigures, h: &str, from: &Path) -> String {
    let link =
        |p: &std::path::PathBuf| p.strip_prefix(from).unwrap_or(p).to_string_lossy().replace('\\', "/");
    let png = |files: &[std::path::PathBuf]| {
        files.iter().find(|p| p.extension().is_some_and(|e| e == "png")).map(link)
    };
    let mut r = format!("\n{h} Figures\n\n");
    for (caption, files) in [
        ("CoM tracking error", &figures.com_error),
        ("Robots at the start, passing, and at the end", &figures.snapshots),
        ("Smallest pair distance and obstacle clearance", &figures.distances),
    ] {
        if let Some(f) = png(files) {
            let _ = writeln!(r, "![{caption}]({f})\n");
        }
    }
    if let Some(g) = &figures.gif {
        let _ = writeln!(r, "![The run]({})\n", link(g));
    }
    r
}

/// [`claims`] as a markdown list.
pub fn claims_markdown(run: &RunData) -> String {
    let mut r = String::new();
    for c in claims(run) {
        let _ = writeln!(
            r,
            "- {} the paper: {}. Measured: {}.",
            match c.agrees {
                Some(true) => "Agrees with",
                Some(false) => "**Disagrees** with",
                None => "Cannot judge against",
            },
            c.claim,
            c.measured
        );
    }
    r
}

/// The whole `report.md` of a run folder, with a title and `extra`
/// (e.g. a hardware-in-the-loop section) after the measurements.
pub fn run_report(run: &RunData, figures: &RunFigures, extra: &str) -> String {
    let mut r = format!("# Run report: {}, {} robots\n\n", run.summary.scenario, run.summary.agents);
    r.push_str(extra);
    r.push_str(&run_section(run, figures, 2, &run.dir));
    r
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gains_table_puts_table_i_beside_where_the_paper_has_a_row() {
        let paper = Gains::paper(45).unwrap();
        let t = gains_table(&paper, 45);
        assert!(
            t.contains("| this run | 33.00721 | 24.65109 | 940.15265 | 56.33411 | 46.08719 | 34.66901 |"),
            "{t}"
        );
        assert!(t.contains("| Table I, 45 robots | 33.00721 |"), "{t}");
        assert!(t.contains("These are the paper's Table I gains."));
        let other = Gains { c1a: 1.0, ..paper };
        assert!(!gains_table(&other, 45).contains("These are the paper's"));
        let t = gains_table(&paper, 30);
        assert!(t.contains("Table I has no row for 30 robots.") && !t.contains("| Table I,"), "{t}");
    }
}
