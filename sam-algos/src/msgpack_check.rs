//! A structural check of MessagePack bytes before a decoder sees them: every string, binary
//! and extension fits in the input, and every array or map declares no more elements than the
//! bytes left could hold (each element takes at least one byte). Decoders that preallocate from
//! a declared length (burn's tensor shapes do, found by fuzzing: a 20 KB record asked for
//! 32 GB) are then bounded by the input's size. Iterative, so nesting depth costs no stack.

/// Checks `bytes` holds one well-formed MessagePack value (trailing bytes are allowed) whose
/// declared lengths fit; the error says where it is not.
pub(crate) fn check(bytes: &[u8]) -> Result<(), String> {
    let mut pos = 0usize;
    // Values still to read at each open container level.
    let mut pending: Vec<u64> = vec![1];
    while let Some(top) = pending.last_mut() {
        if *top == 0 {
            pending.pop();
            continue;
        }
        *top -= 1;
        let at = pos;
        let marker = *bytes.get(pos).ok_or("ends in the middle of a value")?;
        pos += 1;
        let left = (bytes.len() - pos) as u64;
        let read = |n: usize, pos: usize| -> Result<u64, String> {
            let b = bytes
                .get(pos..pos + n)
                .ok_or_else(|| format!("byte {at}: length cut short"))?;
            Ok(b.iter().fold(0u64, |acc, &x| (acc << 8) | u64::from(x)))
        };
        // (bytes of payload to skip, elements of a container to expect)
        let (skip, items): (u64, u64) = match marker {
            0x00..=0x7f | 0xe0..=0xff | 0xc0 | 0xc2 | 0xc3 => (0, 0),
            0x80..=0x8f => (0, 2 * u64::from(marker & 0x0f)),
            0x90..=0x9f => (0, u64::from(marker & 0x0f)),
            0xa0..=0xbf => (u64::from(marker & 0x1f), 0),
            0xc4 | 0xd9 => (1 + read(1, pos)?, 0),
            0xc5 | 0xda => (2 + read(2, pos)?, 0),
            0xc6 | 0xdb => (4 + read(4, pos)?, 0),
            0xc7 => (2 + read(1, pos)?, 0),
            0xc8 => (3 + read(2, pos)?, 0),
            0xc9 => (5 + read(4, pos)?, 0),
            0xca | 0xce | 0xd2 => (4, 0),
            0xcb | 0xcf | 0xd3 => (8, 0),
            0xcc | 0xd0 => (1, 0),
            0xcd | 0xd1 => (2, 0),
            0xd4 => (2, 0),
            0xd5 => (3, 0),
            0xd6 => (5, 0),
            0xd7 => (9, 0),
            0xd8 => (17, 0),
            0xdc => (2, read(2, pos)?),
            0xdd => (4, read(4, pos)?),
            0xde => (2, 2 * read(2, pos)?),
            0xdf => (4, 2 * read(4, pos)?),
            0xc1 => return Err(format!("byte {at}: 0xc1 is not a MessagePack marker")),
        };
        if skip > left {
            return Err(format!(
                "byte {at}: a value of {skip} bytes where {left} are left"
            ));
        }
        pos += skip as usize;
        if items > 0 {
            let left = (bytes.len() - pos) as u64;
            if items > left {
                return Err(format!(
                    "byte {at}: a container of {items} elements where {left} bytes are left"
                ));
            }
            pending.push(items);
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::check;

    #[test]
    fn well_formed_values_pass_and_lying_lengths_do_not() {
        let v = rmp_serde::to_vec(&(vec![1u32, 2, 3], "abc", vec![0.5f64; 4], Some(7u8))).unwrap();
        check(&v).unwrap();
        check(&rmp_serde::to_vec(&vec![vec![vec![0u8; 3]; 2]; 2]).unwrap()).unwrap();
        // array32 claiming 2^32-1 elements in 5 bytes; str32 claiming more bytes than follow.
        let e = check(&[0xdd, 0xff, 0xff, 0xff, 0xff]).unwrap_err();
        assert!(e.contains("container of 4294967295 elements"), "{e}");
        assert!(check(&[0xdb, 0, 0, 1, 0, b'a']).is_err());
        assert!(check(&[0x92, 0x01]).is_err(), "cut short");
        assert!(check(&[0xc1]).is_err());
        // Deep nesting is no problem for the check itself.
        let deep: Vec<u8> = std::iter::repeat_n(0x91, 100_000).chain([0x01]).collect();
        check(&deep).unwrap();
    }
}
