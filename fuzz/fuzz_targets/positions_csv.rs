//! Fuzzes the start-positions reader: `parse_positions` on arbitrary UTF-8
//! (after a first byte choosing 2-D or 3-D) never panics, and whatever it
//! accepts has one row per line that is neither blank nor a comment, each of
//! exactly `dimension` finite coordinates of magnitude at most `MAX_COORDINATE`.
#![no_main]

use flocktune::input::positions::parse_positions;
use flocktune::limits::{MAX_AGENTS, MAX_COORDINATE};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&first, rest)) = data.split_first() else { return };
    let dimension = 2 + usize::from(first & 1);
    let Ok(text) = std::str::from_utf8(rest) else { return };
    let Ok(rows) = parse_positions(text, dimension) else { return };
    // A leading byte-order mark (as spreadsheets write) is not part of the first line.
    let body = text.strip_prefix('\u{feff}').unwrap_or(text);
    let lines = body.lines().map(str::trim).filter(|l| !l.is_empty() && !l.starts_with('#')).count();
    assert_eq!(rows.len(), lines, "one row per position line");
    assert!(!rows.is_empty() && rows.len() <= MAX_AGENTS as usize);
    for row in &rows {
        assert_eq!(row.len(), dimension, "{row:?}");
        for x in row {
            assert!(x.is_finite() && x.abs() <= f64::from(MAX_COORDINATE), "{row:?}");
        }
    }
});
