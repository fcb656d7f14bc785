//! Fuzzes the scenario-file reader: arbitrary UTF-8 never panics, whatever
//! `parse_scenario` accepts passes `Scenario::validate`, and its TOML
//! re-serialisation parses back to an equal scenario.
#![no_main]

use flocktune::input::scenario::parse_scenario;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let Ok(scenario) = parse_scenario(text) else { return };
    scenario.validate().expect("an accepted scenario validates");
    // Every value of a validated scenario is finite, so TOML can write it:
    // f32s go out as the f64 of the same value and come back bit for bit.
    let again = toml::to_string(&scenario).expect("an accepted scenario serialises to TOML");
    let back =
        parse_scenario(&again).unwrap_or_else(|e| panic!("re-serialised scenario refused: {e}\n{again}"));
    assert_eq!(back, scenario, "re-serialised as\n{again}");
});
