//! MAVLink over UDP: connection strings and a non-blocking datagram link.
//!
//! The bridge owns its sockets (rather than using the `mavlink` crate's
//! connection types) so that one thread can multiplex many vehicles without
//! blocking, every datagram is parsed on its own (a truncated or corrupt frame
//! can never swallow the next datagram's bytes), and garbage is counted rather
//! than fatal. Frames are MAVLink 2 on the way out; MAVLink 1 and 2 are read.

use std::io;
use std::net::{SocketAddr, ToSocketAddrs, UdpSocket};

use mavlink::dialects::common::MavMessage;
use mavlink::{MavHeader, MavlinkReader};

/// Largest UDP payload read at once.
pub(crate) const DATAGRAM_CAPACITY: usize = 2048;

/// Where a vehicle's MAVLink stream is.
///
/// * `udpin:HOST:PORT` — listen on `HOST:PORT` and answer whoever sends there
///   (PX4 SITL's offboard link sends to 14540 + instance: `udpin:127.0.0.1:14540`;
///   a MAVProxy `--out` target).
/// * `udpout:HOST:PORT`, or `udp:HOST:PORT` — send to the vehicle at
///   `HOST:PORT` from an ephemeral port; the vehicle answers that port (the
///   emulator; a companion link set up to reply to its sender).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Endpoint {
    /// Listen here.
    UdpIn(SocketAddr),
    /// Send to the vehicle here.
    UdpOut(SocketAddr),
}

/// A connection string that cannot be used.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("connection {text:?}: {reason}")]
pub struct EndpointError {
    /// The connection string.
    pub text: String,
    /// Why it is rejected.
    pub reason: String,
}

impl Endpoint {
    /// Parses `udpin:HOST:PORT`, `udpout:HOST:PORT` or `udp:HOST:PORT`.
    ///
    /// # Errors
    /// [`EndpointError`] naming the string and the reason.
    pub fn parse(text: &str) -> Result<Self, EndpointError> {
        let fail = |reason: &str| EndpointError {
            text: text.to_owned(),
            reason: reason.to_owned(),
        };
        let (scheme, rest) = text
            .split_once(':')
            .ok_or_else(|| fail("expected udpin:HOST:PORT, udpout:HOST:PORT or udp:HOST:PORT"))?;
        let address = resolve(rest).map_err(|reason| fail(&reason))?;
        match scheme {
            "udpin" => Ok(Self::UdpIn(address)),
            "udpout" | "udp" => {
                if address.ip().is_unspecified() || address.port() == 0 {
                    return Err(fail("udpout needs the vehicle's address and port"));
                }
                Ok(Self::UdpOut(address))
            }
            other => Err(fail(&format!(
                "unknown scheme {other:?} (expected udpin, udpout or udp)"
            ))),
        }
    }

    /// The address in the string.
    pub fn address(&self) -> SocketAddr {
        match self {
            Self::UdpIn(a) | Self::UdpOut(a) => *a,
        }
    }
}

impl std::fmt::Display for Endpoint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::UdpIn(a) => write!(f, "udpin:{a}"),
            Self::UdpOut(a) => write!(f, "udpout:{a}"),
        }
    }
}

/// `HOST:PORT` to one socket address (the first an address name resolves to).
pub(crate) fn resolve(text: &str) -> Result<SocketAddr, String> {
    if let Ok(address) = text.parse::<SocketAddr>() {
        return Ok(address);
    }
    text.to_socket_addrs()
        .map_err(|e| format!("cannot resolve {text:?}: {e}"))?
        .next()
        .ok_or_else(|| format!("{text:?} resolves to no address"))
}

/// A socket bound for talking to `target`: on the loopback interface when the
/// target is a loopback address, on every interface otherwise.
pub(crate) fn bind_for(target: SocketAddr) -> io::Result<UdpSocket> {
    let local: SocketAddr = match (target.is_ipv4(), target.ip().is_loopback()) {
        (true, true) => ([127, 0, 0, 1], 0).into(),
        (true, false) => ([0, 0, 0, 0], 0).into(),
        (false, true) => (std::net::Ipv6Addr::LOCALHOST, 0).into(),
        (false, false) => (std::net::Ipv6Addr::UNSPECIFIED, 0).into(),
    };
    UdpSocket::bind(local)
}

/// What one received datagram held.
#[derive(Debug, Default)]
pub(crate) struct Datagram {
    /// The CRC-valid frames, in order.
    pub(crate) frames: Vec<(MavHeader, MavMessage)>,
    /// Frames with a valid checksum that did not decode (unknown message,
    /// invalid enum value).
    pub(crate) undecodable: usize,
}

impl Datagram {
    /// Nothing usable in it.
    pub(crate) fn is_garbage(&self) -> bool {
        self.frames.is_empty()
    }
}

/// Parses every MAVLink frame in one datagram; bytes between frames are skipped.
pub(crate) fn parse_datagram(bytes: &[u8]) -> Datagram {
    let mut out = Datagram::default();
    let mut reader = MavlinkReader::new(bytes);
    // Each iteration consumes at least one byte, so this bounds the loop.
    for _ in 0..=bytes.len() {
        match reader.read_any_message::<MavMessage>() {
            Ok(frame) => out.frames.push(frame),
            Err(mavlink::error::MessageReadError::Parse(_)) => out.undecodable += 1,
            Err(_) => break,
        }
    }
    out
}

/// A MAVLink 2 frame of `message` from `header`.
pub(crate) fn encode(header: MavHeader, message: &MavMessage, out: &mut Vec<u8>) {
    out.clear();
    // Writing to a Vec cannot fail.
    let _ = mavlink::write_v2_msg(out, header, message);
}

/// A non-blocking UDP socket speaking MAVLink with one peer.
#[derive(Debug)]
pub(crate) struct Link {
    socket: UdpSocket,
    /// Where frames go; for `udpin`, learnt from the first sender.
    peer: Option<SocketAddr>,
    /// `udpout`: only the configured peer is listened to.
    fixed_peer: bool,
    system_id: u8,
    component_id: u8,
    sequence: u8,
    buffer: Vec<u8>,
    scratch: Vec<u8>,
}

/// A datagram as received.
#[derive(Debug)]
pub(crate) struct Incoming {
    pub(crate) from: SocketAddr,
    pub(crate) datagram: Datagram,
    pub(crate) len: usize,
}

impl Link {
    /// Opens `endpoint`, sending as `system_id`/`component_id`.
    pub(crate) fn open(endpoint: Endpoint, system_id: u8, component_id: u8) -> io::Result<Self> {
        let (socket, peer, fixed_peer) = match endpoint {
            Endpoint::UdpIn(address) => (UdpSocket::bind(address)?, None, false),
            Endpoint::UdpOut(address) => (bind_for(address)?, Some(address), true),
        };
        Self::from_socket(socket, peer, fixed_peer, system_id, component_id)
    }

    /// Wraps a bound socket; `peer` is where frames go until someone else writes.
    pub(crate) fn from_socket(
        socket: UdpSocket,
        peer: Option<SocketAddr>,
        fixed_peer: bool,
        system_id: u8,
        component_id: u8,
    ) -> io::Result<Self> {
        socket.set_nonblocking(true)?;
        Ok(Self {
            socket,
            peer,
            fixed_peer,
            system_id,
            component_id,
            sequence: 0,
            buffer: vec![0; DATAGRAM_CAPACITY],
            scratch: Vec::with_capacity(300),
        })
    }

    pub(crate) fn local_addr(&self) -> io::Result<SocketAddr> {
        self.socket.local_addr()
    }

    #[cfg(test)]
    pub(crate) fn peer(&self) -> Option<SocketAddr> {
        self.peer
    }

    /// Sends `message` to the peer; `Ok(false)` when there is none yet.
    pub(crate) fn send(&mut self, message: &MavMessage) -> io::Result<bool> {
        let Some(peer) = self.peer else {
            return Ok(false);
        };
        let header = MavHeader {
            system_id: u32::from(self.system_id),
            component_id: self.component_id,
            sequence: self.sequence,
        };
        self.sequence = self.sequence.wrapping_add(1);
        encode(header, message, &mut self.scratch);
        self.socket.send_to(&self.scratch, peer)?;
        Ok(true)
    }

    /// Sends `bytes` as they are to the peer; `Ok(false)` when there is none.
    pub(crate) fn send_raw(&mut self, bytes: &[u8]) -> io::Result<bool> {
        let Some(peer) = self.peer else {
            return Ok(false);
        };
        self.socket.send_to(bytes, peer)?;
        Ok(true)
    }

    /// The next datagram waiting, if any. Datagrams from anyone but a fixed peer
    /// are returned too (the caller counts them as foreign); for a `udpin` link
    /// the first sender of a CRC-valid frame becomes the peer.
    pub(crate) fn receive(&mut self) -> io::Result<Option<Incoming>> {
        loop {
            match self.socket.recv_from(&mut self.buffer) {
                Ok((len, from)) => {
                    let datagram = parse_datagram(&self.buffer[..len]);
                    if self.peer.is_none() && !self.fixed_peer && !datagram.is_garbage() {
                        self.peer = Some(from);
                    }
                    return Ok(Some(Incoming {
                        from,
                        datagram,
                        len,
                    }));
                }
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => return Ok(None),
                // ICMP "port unreachable" echoes of earlier sends surface here on
                // some systems; they say nothing about this datagram.
                Err(e) if e.kind() == io::ErrorKind::ConnectionRefused => continue,
                Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
                Err(e) => return Err(e),
            }
        }
    }

    /// Whether a datagram from `from` belongs to this link's peer.
    pub(crate) fn is_peer(&self, from: SocketAddr) -> bool {
        self.peer.is_none_or(|p| p == from)
    }

    /// Lets later datagrams from `from` take over as the peer (the emulator
    /// answers whoever spoke last).
    pub(crate) fn set_peer(&mut self, peer: SocketAddr) {
        self.peer = Some(peer);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::common::{HEARTBEAT_DATA, MavAutopilot, MavModeFlag, MavState, MavType};

    fn heartbeat() -> MavMessage {
        MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: 393_216,
            mavtype: MavType::MAV_TYPE_QUADROTOR,
            autopilot: MavAutopilot::MAV_AUTOPILOT_PX4,
            base_mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
            system_status: MavState::MAV_STATE_STANDBY,
            mavlink_version: 3,
        })
    }

    #[test]
    fn connection_strings() {
        assert_eq!(
            Endpoint::parse("udp:127.0.0.1:14540"),
            Ok(Endpoint::UdpOut("127.0.0.1:14540".parse().unwrap()))
        );
        assert_eq!(
            Endpoint::parse("udpin:0.0.0.0:14540").unwrap().to_string(),
            "udpin:0.0.0.0:14540"
        );
        assert_eq!(
            Endpoint::parse("udpout:[::1]:5000"),
            Ok(Endpoint::UdpOut("[::1]:5000".parse().unwrap()))
        );
        for bad in [
            "127.0.0.1:14540",
            "tcp:127.0.0.1:5760",
            "udp:nowhere",
            "udp:0.0.0.0:5",
        ] {
            assert!(Endpoint::parse(bad).is_err(), "{bad}");
        }
        let e = Endpoint::parse("serial:/dev/ttyUSB0").unwrap_err();
        assert!(
            e.to_string()
                .starts_with("connection \"serial:/dev/ttyUSB0\""),
            "{e}"
        );
    }

    #[test]
    fn frames_round_trip_and_garbage_is_skipped() {
        let header = MavHeader {
            system_id: 7,
            component_id: 1,
            sequence: 42,
        };
        let mut bytes = Vec::new();
        encode(header, &heartbeat(), &mut bytes);
        assert_eq!(bytes[0], 0xFD, "MAVLink 2");
        // Two frames with junk around them.
        let mut datagram = b"junk".to_vec();
        datagram.extend_from_slice(&bytes);
        datagram.extend_from_slice(&[0xFD, 0x09, 0x00]);
        datagram.extend_from_slice(&bytes);
        let parsed = parse_datagram(&datagram);
        assert_eq!(parsed.frames.len(), 2);
        assert_eq!(parsed.frames[0].0, header);
        assert_eq!(parsed.frames[1].1, heartbeat());
        // A flipped payload byte breaks the checksum: nothing is returned.
        let mut corrupt = bytes.clone();
        corrupt[12] ^= 0x55;
        assert!(parse_datagram(&corrupt).is_garbage());
        assert!(parse_datagram(&bytes[..bytes.len() - 1]).is_garbage());
        assert!(parse_datagram(&[]).is_garbage());
    }

    #[test]
    fn udpin_learns_its_peer_from_the_first_valid_frame() {
        let mut listener =
            Link::open(Endpoint::UdpIn("127.0.0.1:0".parse().unwrap()), 1, 1).unwrap();
        let target = listener.local_addr().unwrap();
        let mut talker = Link::open(Endpoint::UdpOut(target), 245, 191).unwrap();
        assert!(listener.send(&heartbeat()).is_ok_and(|sent| !sent));
        let junk = UdpSocket::bind("127.0.0.1:0").unwrap();
        junk.send_to(b"not mavlink", target).unwrap();
        assert!(talker.send(&heartbeat()).unwrap());
        let mut got = Vec::new();
        for _ in 0..2000 {
            if let Some(incoming) = listener.receive().unwrap() {
                got.push(incoming);
                if got.len() == 2 {
                    break;
                }
            } else {
                std::thread::sleep(std::time::Duration::from_micros(200));
            }
        }
        assert_eq!(got.len(), 2);
        assert_eq!(got.iter().filter(|g| g.datagram.is_garbage()).count(), 1);
        let valid = got.iter().find(|g| !g.datagram.is_garbage()).unwrap();
        assert_eq!(valid.datagram.frames[0].0.system_id, 245);
        assert_eq!(listener.peer(), Some(talker.local_addr().unwrap()));
    }
}
