//! The radio packet: one fixed-size frame per camera frame carrying the
//! wheel speeds of all five robots. Encoder and decoder are pure functions.
//!
//! Layout (26 bytes, multi-byte fields little-endian), documented for
//! firmware authors in `schemas/radio-packet.md`:
//!
//! | bytes  | field                                                   |
//! |--------|---------------------------------------------------------|
//! | 0..2   | start marker `0xAA 0x55`                                |
//! | 2      | sequence number, wrapping at 256                        |
//! | 3      | flags: bit 0 HALT (stop all motors), bit 1 SPIN         |
//! | 4..24  | 5 x (left, right) wheel speed, `i16` in 0.1 mm/s units  |
//! | 24..26 | CRC-16/CCITT-FALSE over bytes 2..24                     |

use crate::field::TEAM_SIZE;

pub const START: [u8; 2] = [0xAA, 0x55];
pub const PACKET_LEN: usize = 26;
pub const FLAG_HALT: u8 = 0b01;
pub const FLAG_SPIN: u8 = 0b10;
/// Wheel speed unit on the wire, in mm/s.
pub const SPEED_UNIT_MM_S: f64 = 0.1;
/// The fastest wheel speed a packet carries, either way: 3276.7 mm/s.
pub const MAX_WHEEL_SPEED_MM_S: f64 = 3276.7; // i16::MAX units of SPEED_UNIT_MM_S

const CRC: crc::Crc<u16> = crc::Crc::<u16>::new(&crc::CRC_16_IBM_3740);

/// Wheel speeds for one robot, in mm/s.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct WheelSpeeds {
    pub left_mm_s: f64,
    pub right_mm_s: f64,
}

/// A decoded packet.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Packet {
    pub sequence: u8,
    pub halt: bool,
    pub spin: bool,
    /// Indexed by robot id.
    pub wheels: [WheelSpeeds; TEAM_SIZE],
}

impl Packet {
    /// A packet that stops every robot.
    pub fn halt(sequence: u8) -> Packet {
        Packet { sequence, halt: true, spin: false, wheels: [WheelSpeeds::default(); TEAM_SIZE] }
    }

    /// The wheel speeds (left, right, mm/s) the packet commands each robot,
    /// by id: all stopped when it halts.
    pub fn commanded(&self) -> [(f64, f64); TEAM_SIZE] {
        self.wheels.map(|w| if self.halt { (0.0, 0.0) } else { (w.left_mm_s, w.right_mm_s) })
    }
}

/// Why bytes are not a packet.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PacketError {
    #[error("packet is {len} bytes, expected {PACKET_LEN}")]
    Length { len: usize },
    #[error("packet does not start with the marker AA 55")]
    Marker,
    #[error("packet CRC is {found:04x}, computed {computed:04x}")]
    Crc { found: u16, computed: u16 },
    #[error("packet has unknown flag bits {flags:08b}")]
    Flags { flags: u8 },
}

fn to_wire(speed_mm_s: f64) -> i16 {
    let units = (speed_mm_s / SPEED_UNIT_MM_S).round();
    if units.is_nan() {
        0
    } else {
        units.clamp(f64::from(i16::MIN), f64::from(i16::MAX)) as i16
    }
}

/// Encode a packet. Speeds beyond the wire range (±3276.7 mm/s) saturate,
/// NaN becomes 0.
pub fn encode(packet: &Packet) -> [u8; PACKET_LEN] {
    let mut out = [0u8; PACKET_LEN];
    out[..2].copy_from_slice(&START);
    out[2] = packet.sequence;
    out[3] = if packet.halt { FLAG_HALT } else { 0 } | if packet.spin { FLAG_SPIN } else { 0 };
    for (i, w) in packet.wheels.iter().enumerate() {
        let at = 4 + 4 * i;
        let (left, right) = if packet.halt { (0, 0) } else { (to_wire(w.left_mm_s), to_wire(w.right_mm_s)) };
        out[at..at + 2].copy_from_slice(&left.to_le_bytes());
        out[at + 2..at + 4].copy_from_slice(&right.to_le_bytes());
    }
    let crc = CRC.checksum(&out[2..24]);
    out[24..26].copy_from_slice(&crc.to_le_bytes());
    out
}

/// Decode one packet, checking marker, CRC and flags.
pub fn decode(bytes: &[u8]) -> Result<Packet, PacketError> {
    if bytes.len() != PACKET_LEN {
        return Err(PacketError::Length { len: bytes.len() });
    }
    if bytes[..2] != START {
        return Err(PacketError::Marker);
    }
    let found = u16::from_le_bytes([bytes[24], bytes[25]]);
    let computed = CRC.checksum(&bytes[2..24]);
    if found != computed {
        return Err(PacketError::Crc { found, computed });
    }
    let flags = bytes[3];
    if flags & !(FLAG_HALT | FLAG_SPIN) != 0 {
        return Err(PacketError::Flags { flags });
    }
    let mut wheels = [WheelSpeeds::default(); TEAM_SIZE];
    for (i, w) in wheels.iter_mut().enumerate() {
        let at = 4 + 4 * i;
        w.left_mm_s = f64::from(i16::from_le_bytes([bytes[at], bytes[at + 1]])) * SPEED_UNIT_MM_S;
        w.right_mm_s = f64::from(i16::from_le_bytes([bytes[at + 2], bytes[at + 3]])) * SPEED_UNIT_MM_S;
    }
    Ok(Packet { sequence: bytes[2], halt: flags & FLAG_HALT != 0, spin: flags & FLAG_SPIN != 0, wheels })
}

/// Finds packets in a byte stream that may start mid-packet or hold noise,
/// as a receiver on a radio link sees it.
#[derive(Default)]
pub struct Deframer {
    buf: Vec<u8>,
    /// Bytes skipped while hunting for a valid packet.
    pub skipped_bytes: u64,
}

impl Deframer {
    /// Feed bytes; returns every valid packet completed by them.
    pub fn push(&mut self, bytes: &[u8]) -> Vec<Packet> {
        self.buf.extend_from_slice(bytes);
        let mut packets = Vec::new();
        let mut start = 0;
        while self.buf.len() - start >= PACKET_LEN {
            let window = &self.buf[start..start + PACKET_LEN];
            match decode(window) {
                Ok(p) => {
                    packets.push(p);
                    start += PACKET_LEN;
                }
                Err(_) => {
                    start += 1;
                    self.skipped_bytes += 1;
                }
            }
        }
        self.buf.drain(..start);
        packets
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn sample() -> Packet {
        let mut wheels = [WheelSpeeds::default(); TEAM_SIZE];
        for (i, w) in wheels.iter_mut().enumerate() {
            w.left_mm_s = 100.0 * i as f64 - 250.5;
            w.right_mm_s = -80.0 * i as f64 + 1234.5;
        }
        Packet { sequence: 200, halt: false, spin: true, wheels }
    }

    #[test]
    fn round_trips_at_wire_resolution() {
        let p = sample();
        let bytes = encode(&p);
        assert_eq!(bytes[..2], START);
        assert_eq!(decode(&bytes).unwrap(), p);
    }

    #[test]
    fn saturates_and_zeroes_nan() {
        let mut p = sample();
        p.wheels[0] = WheelSpeeds { left_mm_s: 1e9, right_mm_s: f64::NAN };
        let d = decode(&encode(&p)).unwrap();
        assert_eq!(d.wheels[0].left_mm_s, f64::from(i16::MAX) * SPEED_UNIT_MM_S);
        assert_eq!(d.wheels[0].right_mm_s, 0.0);
    }

    #[test]
    fn halt_zeroes_every_wheel() {
        let mut p = sample();
        p.halt = true;
        let d = decode(&encode(&p)).unwrap();
        assert!(d.halt);
        assert!(d.wheels.iter().all(|w| w.left_mm_s == 0.0 && w.right_mm_s == 0.0));
        assert_eq!(decode(&encode(&Packet::halt(3))).unwrap().sequence, 3);
    }

    #[test]
    fn every_single_bit_flip_is_rejected() {
        let bytes = encode(&sample());
        for i in 0..PACKET_LEN {
            for bit in 0..8 {
                let mut b = bytes;
                b[i] ^= 1 << bit;
                assert!(decode(&b).is_err(), "flip of byte {i} bit {bit} accepted");
            }
        }
    }

    #[test]
    fn wrong_lengths_and_markers_are_named() {
        assert_eq!(decode(&[0xAA]), Err(PacketError::Length { len: 1 }));
        let mut b = encode(&sample());
        b[0] = 0;
        assert_eq!(decode(&b), Err(PacketError::Marker));
    }

    #[test]
    fn the_deframer_resynchronises_after_noise() {
        let mut stream = vec![0x55, 0xAA, 0x13];
        stream.extend_from_slice(&encode(&sample()));
        stream.extend_from_slice(&[0xAA, 0x55, 1]);
        stream.extend_from_slice(&encode(&Packet::halt(7)));
        let mut d = Deframer::default();
        let mut got = Vec::new();
        for chunk in stream.chunks(5) {
            got.extend(d.push(chunk));
        }
        assert_eq!(got, vec![sample(), Packet::halt(7)]);
        assert_eq!(d.skipped_bytes, 6);
    }

    proptest! {
        #[test]
        fn decode_never_panics(bytes in proptest::collection::vec(any::<u8>(), 0..64)) {
            let _ = decode(&bytes);
        }

        #[test]
        fn round_trip(seq in any::<u8>(), spin in any::<bool>(), speeds in proptest::collection::vec(-3000.0f64..3000.0, 10)) {
            let mut wheels = [WheelSpeeds::default(); TEAM_SIZE];
            for (i, w) in wheels.iter_mut().enumerate() {
                w.left_mm_s = speeds[2 * i];
                w.right_mm_s = speeds[2 * i + 1];
            }
            let d = decode(&encode(&Packet { sequence: seq, halt: false, spin, wheels })).unwrap();
            prop_assert_eq!(d.sequence, seq);
            prop_assert_eq!(d.spin, spin);
            for (a, b) in d.wheels.iter().zip(&wheels) {
                prop_assert!((a.left_mm_s - b.left_mm_s).abs() <= SPEED_UNIT_MM_S / 2.0 + 1e-9);
                prop_assert!((a.right_mm_s - b.right_mm_s).abs() <= SPEED_UNIT_MM_S / 2.0 + 1e-9);
            }
        }
    }
}
