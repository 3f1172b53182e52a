//! The shipped MuJoCo models are Gymnasium 1.4.0's, byte for byte: checked against the
//! hashes in the wheel's own RECORD file.

use sha2::{Digest, Sha256};

/// Unpadded URL-safe base64, the encoding of wheel RECORD hashes.
fn b64url(bytes: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789-_";
    let mut out = String::new();
    for chunk in bytes.chunks(3) {
        let b = [
            chunk[0],
            *chunk.get(1).unwrap_or(&0),
            *chunk.get(2).unwrap_or(&0),
        ];
        let n = ((b[0] as u32) << 16) | ((b[1] as u32) << 8) | b[2] as u32;
        for k in 0..=chunk.len() {
            out.push(A[((n >> (18 - 6 * k)) & 63) as usize] as char);
        }
    }
    out
}

#[test]
fn b64url_matches_a_known_value() {
    // base64("hello") = "aGVsbG8=".
    assert_eq!(b64url(b"hello"), "aGVsbG8");
}

#[test]
fn mujoco_models_match_gymnasium_1_4_0() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/mujoco");
    let record = std::fs::read_to_string(dir.join("RECORD-gymnasium-1.4.0")).unwrap();
    let mut checked = 0;
    for line in record.lines() {
        let mut parts = line.split(',');
        let path = parts.next().unwrap();
        let hash = parts.next().unwrap().strip_prefix("sha256=").unwrap();
        let size: usize = parts.next().unwrap().parse().unwrap();
        let name = path.rsplit('/').next().unwrap();
        let bytes = std::fs::read(dir.join(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(bytes.len(), size, "{name}: size");
        assert_eq!(b64url(&Sha256::digest(&bytes)), hash, "{name}: sha256");
        checked += 1;
    }
    assert_eq!(checked, 4);
}
