//! The FIRASim protocol's sockets: environments in on a unicast address or
//! a multicast group, packets out to the simulator's command port.

use std::net::{Ipv4Addr, SocketAddr, UdpSocket};
use std::time::Duration;

use prost::Message as _;

use crate::msg::fira::sim_to_ref::{Environment, Packet};
use crate::sim::firasim::{FiraConfig, Transport};

/// The sockets of one simulator.
pub struct UdpTransport {
    vision: UdpSocket,
    commands: UdpSocket,
    command_addr: SocketAddr,
    vision_addr: SocketAddr,
    buffer: Vec<u8>,
}

fn addr(what: &str, text: &str) -> Result<SocketAddr, String> {
    text.parse().map_err(|e| format!("{what} {text:?} is not an address and port: {e}"))
}

impl UdpTransport {
    /// Bind the environment address (joining it when it is a multicast
    /// group) and aim at the command address.
    pub fn open(config: &FiraConfig) -> Result<UdpTransport, String> {
        let vision_addr = addr("the FIRASim vision address", &config.vision_addr)?;
        let command_addr = addr("the FIRASim command address", &config.command_addr)?;
        let vision = match vision_addr {
            SocketAddr::V4(v4) if v4.ip().is_multicast() => {
                let socket = UdpSocket::bind((Ipv4Addr::UNSPECIFIED, v4.port())).map_err(|e| format!("{vision_addr}: cannot listen: {e}"))?;
                socket.join_multicast_v4(v4.ip(), &Ipv4Addr::UNSPECIFIED).map_err(|e| format!("{vision_addr}: cannot join the group: {e}"))?;
                socket
            }
            other => UdpSocket::bind(other).map_err(|e| format!("{other}: cannot listen: {e}"))?,
        };
        vision.set_read_timeout(Some(Duration::from_millis(config.timeout_ms.max(1)))).map_err(|e| e.to_string())?;
        let local = if command_addr.is_ipv4() { "0.0.0.0:0" } else { "[::]:0" };
        let commands = UdpSocket::bind(local).map_err(|e| format!("a socket for {command_addr}: {e}"))?;
        Ok(UdpTransport { vision, commands, command_addr, vision_addr, buffer: vec![0; 65_536] })
    }
}

impl Transport for UdpTransport {
    fn send(&mut self, packet: &Packet) -> Result<(), String> {
        // Environments that came before this packet are stale.
        self.vision.set_nonblocking(true).map_err(|e| e.to_string())?;
        while self.vision.recv(&mut self.buffer).is_ok() {}
        self.vision.set_nonblocking(false).map_err(|e| e.to_string())?;
        self.commands.send_to(&packet.encode_to_vec(), self.command_addr).map_err(|e| format!("{}: cannot send: {e}", self.command_addr))?;
        Ok(())
    }

    fn receive(&mut self) -> Result<Environment, String> {
        let n = self.vision.recv(&mut self.buffer).map_err(|e| match e.kind() {
            std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut => {
                format!("no environment from the simulator on {} (is it running, sending there?)", self.vision_addr)
            }
            _ => format!("{}: {e}", self.vision_addr),
        })?;
        Environment::decode(&self.buffer[..n]).map_err(|e| format!("{}: not a FIRASim environment: {e}", self.vision_addr))
    }
}
