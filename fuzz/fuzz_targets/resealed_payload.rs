//! Arbitrary bytes after the magic and version, with the checksum recomputed, so that the
//! fuzzer gets past the CRC and exercises the payload decoder and validation.
#![no_main]

mod shared;

const CRC32: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC);

libfuzzer_sys::fuzz_target!(|bytes: &[u8]| {
    if bytes.len() < 5 {
        return;
    }
    let mut file = bytes.to_vec();
    file[..4].copy_from_slice(&taac_infer::format::MAGIC);
    file[4] = taac_infer::format::FORMAT_VERSION as u8;
    let crc = CRC32.checksum(&file);
    file.extend_from_slice(&crc.to_le_bytes());
    shared::decode_then_decide(&file);
});
