//! The RF link: Velocities in, bytes to the robots. Pure encoding and
//! decoding here; the serial port is opened only at the edge.

pub mod packet;
