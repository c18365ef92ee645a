#![no_main]

use libfuzzer_sys::fuzz_target;

// The cfclient CSV parser and importer must return Ok or Err, never panic.
fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = wespr::logs::csv::parse_cfclient(text);
        let _ = wespr::logs::csv::parse_mocap(text);
    }
    let _ = wespr::logs::csv::import_cfclient(data, "fuzz.csv");
});
