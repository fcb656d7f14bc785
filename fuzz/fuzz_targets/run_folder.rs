//! Fuzzes the run-folder readers of `flocktune::output::rundata`. The input
//! is a robot count n (first byte), then `summary.json`, `scenario.json`,
//! `metrics.csv`, `history.csv` and `trajectories.csv` separated by NUL
//! bytes. None panics; an accepted summary has the sizes it is checked for,
//! an accepted scenario validates and its JSON reads back equal, accepted
//! metrics have strictly increasing steps, accepted history rows have 1 to
//! `MAX_AGENTS` robots, and when `stream_positions` (over the accepted
//! metrics, or none) returns Ok it called f once per metrics row, in order,
//! with n positions each.
#![no_main]

use flocktune::limits::{MAX_AGENTS, MAX_STEPS};
use flocktune::output::rundata::{
    parse_history, parse_metrics, parse_scenario_json, parse_summary, stream_positions, DataError,
};
use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let Some((&n, rest)) = data.split_first() else { return };
    let n = usize::from(n);
    let mut parts = rest.splitn(5, |&b| b == 0);
    let mut text = || parts.next().and_then(|p| std::str::from_utf8(p).ok());
    let path = Path::new("x");
    let (summary, scenario, metrics, history) = (text(), text(), text(), text());
    let trajectories = parts.next().unwrap_or_default();

    if let Some(Ok(s)) = summary.map(|t| parse_summary(path, t)) {
        assert!(s.agents >= 1 && s.agents <= MAX_AGENTS as usize, "{} robots", s.agents);
        assert!(s.dimension == 2 || s.dimension == 3, "dimension {}", s.dimension);
        assert!(s.steps <= MAX_STEPS, "{} steps", s.steps);
    }
    if let Some(Ok(s)) = scenario.map(|t| parse_scenario_json(path, t)) {
        s.validate().expect("an accepted scenario validates");
        let json = serde_json::to_string(&s).expect("a scenario serialises");
        let back = parse_scenario_json(path, &json).expect("its JSON reads back");
        assert_eq!(back, s, "written as {json}");
    }
    if let Some(Ok(h)) = history.map(|t| parse_history(path, t)) {
        assert!(h.iter().all(|r| r.agents >= 1 && r.agents <= MAX_AGENTS as usize));
    }
    let metrics = match metrics.map(|t| parse_metrics(path, t)) {
        Some(Ok(m)) => {
            assert!(!m.is_empty(), "accepted metrics have a row");
            assert!(m.windows(2).all(|w| w[0].step < w[1].step), "steps strictly increase");
            assert!(m.iter().all(|r| r.step <= MAX_STEPS));
            m
        }
        _ => Vec::new(),
    };
    let mut calls = 0;
    let streamed = stream_positions(path, trajectories, &metrics, n, |s, positions| {
        assert_eq!(s, calls, "f called out of order");
        assert_eq!(positions.len(), n, "f called with the wrong number of robots");
        calls += 1;
        Ok::<(), DataError>(())
    });
    if streamed.is_ok() {
        assert_eq!(calls, metrics.len(), "f called once per metrics row");
    }
});
