//! A robot team's radio receiver, as the simulated robots run it: packets
//! are decoded like the firmware does, repeats and corrupt packets are
//! dropped, and each packet's wheel speeds take effect exactly one dead time
//! after the pipeline sent it.

use std::collections::VecDeque;

use crate::field::TEAM_SIZE;
use crate::msg::v1::RadioPacket;
use crate::radio::packet::{self, Packet};

/// Packets in flight and the wheel speeds in effect, for one team.
#[derive(Clone, Debug)]
pub struct Receiver {
    dead_ns: u64,
    /// Packets received with their send time, not yet in effect.
    queue: VecDeque<(u64, Packet)>,
    /// Wheel speeds (left, right) in effect per robot id, mm/s.
    commands: [(f64, f64); TEAM_SIZE],
    last_sequence: Option<u32>,
}

impl Receiver {
    pub fn new(dead_time_ms: f64) -> Receiver {
        Receiver {
            dead_ns: (dead_time_ms.max(0.0) * 1e6).round() as u64,
            queue: VecDeque::new(),
            commands: [(0.0, 0.0); TEAM_SIZE],
            last_sequence: None,
        }
    }

    /// Take a packet off the air. The dead time counts from its header time
    /// (when the pipeline sent it), so it is the whole delay from command to
    /// motion.
    pub fn receive(&mut self, now_ns: u64, radio: &RadioPacket) {
        let sent_ns = radio.header.map_or(now_ns, |h| h.log_time_ns);
        if self.last_sequence == Some(radio.sequence) {
            return;
        }
        if let Ok(p) = packet::decode(&radio.payload) {
            self.last_sequence = Some(radio.sequence);
            self.queue.push_back((sent_ns, p));
        }
    }

    /// When the next packet takes effect, if that is at or before `until_ns`.
    pub fn next_due(&self, until_ns: u64) -> Option<u64> {
        self.queue.front().map(|(sent, _)| sent + self.dead_ns).filter(|due| *due <= until_ns)
    }

    /// Put every packet due at or before `now_ns` into effect.
    pub fn apply_due(&mut self, now_ns: u64) {
        while self.next_due(now_ns).is_some() {
            if let Some((_, p)) = self.queue.pop_front() {
                self.commands = p.commanded();
            }
        }
    }

    /// Robot `id` runs at `wheels` until a packet says otherwise (a world
    /// started mid-match, whose packets before the start are unknown).
    pub fn hold(&mut self, id: usize, wheels: (f64, f64)) {
        if let Some(c) = self.commands.get_mut(id) {
            *c = wheels;
        }
    }

    /// Forget the last packet's sequence number: packets from another
    /// encoder follow (a world started from a log, whose pipeline counts
    /// afresh), and one that happens to repeat the number is not a repeat.
    pub fn forget_sequence(&mut self) {
        self.last_sequence = None;
    }

    /// The wheel speeds robot `id` is commanded to run at.
    pub fn command(&self, id: usize) -> (f64, f64) {
        self.commands.get(id).copied().unwrap_or((0.0, 0.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::v1::Velocities;
    use crate::radio::packet_for;

    fn radio(sequence: u8, sent_ns: u64, left: f64) -> RadioPacket {
        let mut v = Velocities::default();
        v.commands.push(crate::msg::v1::WheelCommand { robot_id: 2, left_mm_s: left, right_mm_s: -left, ..Default::default() });
        RadioPacket {
            header: crate::msg::header(0, sent_ns),
            sequence: u32::from(sequence),
            payload: packet::encode(&packet_for(&v, sequence)).to_vec(),
            ..Default::default()
        }
    }

    #[test]
    fn a_packet_takes_effect_one_dead_time_after_it_was_sent() {
        let mut rx = Receiver::new(99.0);
        rx.receive(0, &radio(0, 0, 300.0));
        rx.apply_due(98_999_999);
        assert_eq!(rx.command(2), (0.0, 0.0));
        rx.apply_due(99_000_000);
        assert_eq!(rx.command(2), (300.0, -300.0));
    }

    #[test]
    fn repeats_and_corrupt_packets_are_dropped() {
        let mut rx = Receiver::new(0.0);
        rx.receive(0, &radio(4, 0, 200.0));
        rx.receive(0, &radio(4, 0, 500.0));
        let mut bad = radio(5, 0, 700.0);
        bad.payload[3] ^= 0xFF;
        rx.receive(0, &bad);
        rx.apply_due(0);
        assert_eq!(rx.command(2), (200.0, -200.0));
    }
}
