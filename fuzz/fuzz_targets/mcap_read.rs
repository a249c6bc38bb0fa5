//! The MCAP reading path: any bytes, read record by record. Errors are fine, panics are not.
#![no_main]

use libfuzzer_sys::fuzz_target;
use posefix::io::source::Source;

fuzz_target!(|data: &[u8]| {
    let reader = Box::new(std::io::Cursor::new(data.to_vec()));
    let Ok(mut source) = Source::from_reader("fuzz".into(), reader, None) else {
        return;
    };
    let mut records = 0usize;
    let _ = source.for_each_record(|_record| -> Result<(), posefix::io::source::SourceError> {
        records += 1;
        Ok(())
    });
    assert!(source.consumed() <= data.len() as u64);
});
