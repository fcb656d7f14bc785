//! Integers written as decimal or hexadecimal digits straight into a
//! [`fmt::Write`], without `core::fmt`'s integer formatting: what a robot
//! prints at boot (flock size, dimension, risk bound, key, sequence) costs
//! a controller-only image of 32 KiB about a kilobyte less this way
//! (`docs/memory.md`).

use core::fmt;

/// Writes `n` in decimal, without leading zeros.
///
/// ```
/// let mut s = heapless::String::<32>::new();
/// flocktune_shared::digits::write_decimal(&mut s, 4_000_000_000).unwrap();
/// flocktune_shared::digits::write_decimal(&mut s, 0).unwrap();
/// assert_eq!(s, "40000000000");
/// ```
pub fn write_decimal(out: &mut impl fmt::Write, n: u32) -> fmt::Result {
    // u32::MAX has 10 digits.
    let mut digits = [0u8; 10];
    let mut i = digits.len();
    let mut rest = n;
    loop {
        i -= 1;
        digits[i] = b'0' + (rest % 10) as u8;
        rest /= 10;
        if rest == 0 {
            break;
        }
    }
    digits[i..].iter().try_for_each(|&d| out.write_char(char::from(d)))
}

/// Writes each byte of `bytes` as two lower-case hexadecimal digits.
///
/// ```
/// let mut s = heapless::String::<8>::new();
/// flocktune_shared::digits::write_hex(&mut s, &[0xd7, 0x05]).unwrap();
/// assert_eq!(s, "d705");
/// ```
pub fn write_hex(out: &mut impl fmt::Write, bytes: &[u8]) -> fmt::Result {
    const HEX: &[u8; 16] = b"0123456789abcdef";
    bytes.iter().try_for_each(|&b| {
        out.write_char(char::from(HEX[usize::from(b >> 4)]))?;
        out.write_char(char::from(HEX[usize::from(b & 0x0f)]))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decimal_digits_match_core_fmt() {
        for n in [0, 1, 9, 10, 99, 100, 45, 115, 4_294_967_295, 1_000_000_007] {
            let mut s = heapless::String::<16>::new();
            write_decimal(&mut s, n).unwrap();
            let mut t = heapless::String::<16>::new();
            fmt::write(&mut t, format_args!("{n}")).unwrap();
            assert_eq!(s, t);
        }
    }
}
