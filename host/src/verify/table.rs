//! A verification's summary as one table, defined once and rendered as
//! text (what `verify` prints) and as Markdown (`report.md`); its JSON is
//! the same [`VerifySummary`] serialised (`verify --json`,
//! `verification.json`). A figure some trials leave undefined (F of a run
//! that stopped at its start) says in how many, in every rendering.

use super::stats::{Percentiles, VerifySummary};
use std::fmt::Write as _;

/// What one row of the table holds for one gain set.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Value {
    /// `n` of `of` trials.
    Share {
        /// Trials counted.
        n: usize,
        /// Trials run.
        of: usize,
    },
    /// The spread of a figure over the trials where it is defined.
    Spread {
        /// Its percentiles (`None`: no trial defines it).
        percentiles: Option<Percentiles>,
        /// Trials that do not define it.
        undefined: usize,
    },
}

/// One row: its name and its value.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Row {
    /// The row's name.
    pub name: &'static str,
    /// Its value.
    pub value: Value,
}

/// A count of trials, with its share: "3 of 100 (3 %)".
pub fn share(n: usize, of: usize) -> String {
    format!("{n} of {of} ({:.0} %)", 100.0 * n as f64 / of.max(1) as f64)
}

/// How many rows [`share_rows`] gives.
pub const SHARE_ROWS: usize = 6;

/// The rows counting trials: contacts, new contacts, obstacle entries,
/// flocks connected at the end, robots at rest at the end, divergences.
pub fn share_rows(s: &VerifySummary) -> [Row; SHARE_ROWS] {
    let row = |name, n| Row { name, value: Value::Share { n, of: s.trials } };
    [
        row("trials with contacts", s.trials_with_contacts),
        row("trials with new contacts after the start", s.trials_with_contacts_after_start),
        row("trials with obstacle entries", s.trials_with_obstacle_entries),
        row("trials connected at the end", s.trials_connected_at_end),
        row("trials with robots at rest at the end", s.trials_with_robots_at_rest),
        row("trials diverged", s.trials_diverged),
    ]
}

/// The rows of each figure's spread; the obstacle rows only where there
/// are obstacles.
pub fn spread_rows(s: &VerifySummary, obstacles: bool) -> Vec<Row> {
    let row = |name, p: Option<Percentiles>| Row {
        name,
        value: Value::Spread { percentiles: p, undefined: s.trials - p.map_or(0, |p| p.count) },
    };
    let mut rows = vec![
        row("F", s.cost_f),
        row("CoM error at k = 180", s.com_error_180),
        row("CoM error at the end", s.com_error_end),
        row("smallest pair distance", s.min_separation),
        row("contacts per trial", s.contacts),
    ];
    if obstacles {
        rows.push(row("smallest obstacle clearance", s.min_clearance));
        rows.push(row("deepest penetration", s.deepest_penetration));
    }
    rows.push(row("time saturated (share)", s.saturated_fraction));
    rows
}

/// Why a figure's spread covers fewer trials than were run, or nothing.
fn gap_note(undefined: usize, of: usize) -> String {
    match undefined {
        0 => String::new(),
        n if n == of => "undefined in every trial".to_owned(),
        n => format!("undefined in {}", share(n, of)),
    }
}

/// The summary as text, one line a row, aligned; the spread rows with
/// their five percentiles.
pub fn text(s: &VerifySummary, obstacles: bool) -> String {
    let mut t = String::new();
    for row in share_rows(s) {
        if let Value::Share { n, of } = row.value {
            let _ = writeln!(t, "{:<41} {}", row.name, share(n, of));
        }
    }
    for (name, n) in [
        ("trials with contacts a live robot was in", s.trials_with_live_contacts),
        ("trials with contacts of unfiltered robots", s.trials_with_unfiltered_contacts),
    ] {
        if let Some(n) = n {
            let _ = writeln!(t, "{name:<41} {}", share(n, s.trials));
        }
    }
    let _ = writeln!(t, "{:<41} {}", RISK_ROW, risk_cell(s));
    let _ = writeln!(t, "{:<41} {:<8} {:<8} {:<8} {:<8} max", "", "min", "p5", "p50", "p95");
    for row in spread_rows(s, obstacles) {
        if let Value::Spread { percentiles, undefined } = row.value {
            let note = gap_note(undefined, s.trials);
            let _ = match percentiles {
                Some(p) => writeln!(
                    t,
                    "{:<41} {:<8.4} {:<8.4} {:<8.4} {:<8.4} {:.4}{}",
                    row.name,
                    p.min,
                    p.p5,
                    p.p50,
                    p.p95,
                    p.max,
                    if note.is_empty() { String::new() } else { format!("  ({note})") }
                ),
                None => writeln!(t, "{:<41} -  ({note})", row.name),
            };
        }
    }
    t
}

/// The share rows of several gain sets side by side, as a Markdown table.
pub fn markdown_shares(sets: &[(&str, &VerifySummary)]) -> String {
    let mut t = format!("| | {} |\n|---|", sets.iter().map(|s| s.0).collect::<Vec<_>>().join(" | "));
    t += &"---|".repeat(sets.len());
    t += "\n";
    let rows: Vec<[Row; SHARE_ROWS]> = sets.iter().map(|s| share_rows(s.1)).collect();
    for k in 0..SHARE_ROWS {
        let cells: Vec<String> = rows
            .iter()
            .map(|r| match r[k].value {
                Value::Share { n, of } => share(n, of),
                Value::Spread { .. } => String::new(),
            })
            .collect();
        let _ = writeln!(t, "| {} | {} |", rows[0][k].name, cells.join(" | "));
    }
    type Count = fn(&VerifySummary) -> Option<usize>;
    let rows: [(&str, Count); 2] = [
        ("trials with contacts a live robot was in", |s| s.trials_with_live_contacts),
        ("trials with contacts of unfiltered robots", |s| s.trials_with_unfiltered_contacts),
    ];
    for (name, of) in rows {
        if sets.iter().any(|s| of(s.1).is_some()) {
            let cells: Vec<String> = sets
                .iter()
                .map(|s| of(s.1).map_or_else(|| "-".to_owned(), |n| share(n, s.1.trials)))
                .collect();
            let _ = writeln!(t, "| {name} | {} |", cells.join(" | "));
        }
    }
    let risks: Vec<String> = sets.iter().map(|s| risk_cell(s.1)).collect();
    let _ = writeln!(t, "| {RISK_ROW} | {} |", risks.join(" | "));
    t
}

/// The name of the risk bound's row.
const RISK_ROW: &str = "risk per run, 95 % upper bound";

/// The summary's risk bound (rule V4): "at most 2.96 %".
fn risk_cell(s: &VerifySummary) -> String {
    s.risk().map_or_else(|| "-".to_owned(), |b| format!("at most {b}"))
}

/// One gain set's spread rows as a Markdown table.
pub fn markdown_spreads(s: &VerifySummary, obstacles: bool) -> String {
    let mut t = String::from("| figure | min | p5 | median | p95 | max | trials where undefined |\n");
    t += "|---|---|---|---|---|---|---|\n";
    for row in spread_rows(s, obstacles) {
        if let Value::Spread { percentiles, undefined } = row.value {
            let gap = if undefined == 0 { "-".to_owned() } else { share(undefined, s.trials) };
            let _ = match percentiles {
                Some(p) => writeln!(
                    t,
                    "| {} | {:.4} | {:.4} | {:.4} | {:.4} | {:.4} | {gap} |",
                    row.name, p.min, p.p5, p.p50, p.p95, p.max
                ),
                None => writeln!(t, "| {} | - | - | - | - | - | {gap} |", row.name),
            };
        }
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::verify::TrialResult;

    fn trial(k: u32, cost_f: f64) -> TrialResult {
        TrialResult {
            trial: k,
            seed: u64::from(k),
            cost_f,
            com_error_180: Some(1.0),
            com_error_end: 0.5,
            min_separation: Some(2.0),
            contacts: 0,
            contacts_at_start: 0,
            obstacle_contacts: 0,
            min_clearance: None,
            deepest_penetration: 0.0,
            final_components: 1,
            max_components: 1,
            saturated_fraction: 0.0,
            safety_modified_fraction: 0.0,
            safety_infeasible: 0,
            robots_at_rest: 0,
            diverged: false,
            faults: None,
        }
    }

    #[test]
    fn a_figure_undefined_in_some_trials_says_so_and_is_never_a_number() {
        let trials = [trial(0, 0.2), trial(1, f64::NAN), trial(2, 0.4)];
        let s = VerifySummary::of(&trials, 0);
        let text = text(&s, false);
        assert!(text.contains("undefined in 1 of 3 (33 %)"), "{text}");
        assert!(!text.contains("NaN"), "{text}");
        let md = markdown_spreads(&s, false);
        assert!(md.contains("| F | 0.2000 | 0.2000 | 0.2000 | 0.4000 | 0.4000 | 1 of 3 (33 %) |"), "{md}");
        let none = VerifySummary::of(&[trial(0, f64::NAN)], 0);
        assert!(text_of_none(&none).contains("undefined in every trial"));
        assert!(!markdown_spreads(&none, false).contains("NaN"));
    }

    fn text_of_none(s: &VerifySummary) -> String {
        text(s, false)
    }

    #[test]
    fn shares_of_several_sets_line_up() {
        let s = VerifySummary::of(&[trial(0, 0.2)], 0);
        let md = markdown_shares(&[("a", &s), ("b", &s)]);
        assert!(md.starts_with("| | a | b |\n|---|---|---|\n"), "{md}");
        assert!(md.contains("| trials with contacts | 0 of 1 (0 %) | 0 of 1 (0 %) |"), "{md}");
    }
}
