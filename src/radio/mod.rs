//! The RF link: Velocities in, radio packets out. Pure encoding here; the
//! serial port is opened only at the edge (`crate::edge::serial`).

pub mod packet;

use packet::{Packet, WheelSpeeds};

use crate::field::TEAM_SIZE;
use crate::msg::v1::{RadioPacket, Velocities};
use crate::runtime::{Ctx, Current, Stage, StageError};

/// The radio stage: one packet per frame with every robot's wheel speeds.
/// Robots without a command in the frame get zero speed.
#[derive(Default)]
pub struct RadioEncoder {
    sequence: u8,
}

/// The packet for a set of commands.
pub fn packet_for(velocities: &Velocities, sequence: u8) -> Packet {
    let mut wheels = [WheelSpeeds::default(); TEAM_SIZE];
    for c in &velocities.commands {
        if let Some(w) = wheels.get_mut(c.robot_id as usize) {
            *w = WheelSpeeds { left_mm_s: c.left_mm_s, right_mm_s: c.right_mm_s };
        }
    }
    Packet { sequence, halt: false, spin: false, wheels }
}

impl Stage for RadioEncoder {
    type Input = Current<Velocities>;
    type Output = RadioPacket;

    fn step(&mut self, ctx: &Ctx, Current(velocities): Current<Velocities>) -> Result<RadioPacket, StageError> {
        let packet = packet_for(&velocities, self.sequence);
        self.sequence = self.sequence.wrapping_add(1);
        Ok(RadioPacket {
            header: ctx.header(),
            sequence: u32::from(packet.sequence),
            payload: packet::encode(&packet).to_vec(),
            halt: false,
            write_error: String::new(),
        })
    }

    fn reset(&mut self) {
        self.sequence = 0;
    }
}
