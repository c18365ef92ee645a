#![no_main]

use libfuzzer_sys::fuzz_target;

// The uSD parser and the importer on top of it must return Ok or Err, never panic.
fuzz_target!(|data: &[u8]| {
    if let Ok(log) = wespr::logs::usd::parse(data) {
        assert_eq!(log.truncation.records_kept, log.records.len());
        assert!(log.truncation.bytes_lost <= data.len());
    }
    let _ = wespr::logs::usd::import(data, "fuzz", false);
});
