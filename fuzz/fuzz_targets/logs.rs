#![no_main]

use libfuzzer_sys::fuzz_target;
use wespr::logs::{Format, ImportOptions, import_bytes};

// Every importer (uSD salvage and strict, cfclient, the motion-capture exports, rosbag2 with its
// CDR decoders) must return Ok or Err, never panic.
fuzz_target!(|data: &[u8]| {
    let lenient = ImportOptions::default();
    let strict = ImportOptions { strict: true, body: Some("cf231".into()), ..ImportOptions::default() };
    for format in Format::ALL {
        let _ = import_bytes(data, "fuzz", format, &lenient);
        let _ = import_bytes(data, "fuzz", format, &strict);
    }
});
