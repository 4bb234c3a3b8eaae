//! The contract over UDP (docs/PROTOCOL.md, "Over UDP"): the same messages as over shared
//! memory, one per datagram, each after a fixed [`DatagramHeader`] that carries the layout hash
//! and the protocol version. A message's bytes are its shared-memory layout ([`crate::layout`]),
//! little-endian, so one field list describes both transports; the per-magnet arrays at the end
//! of a sample and a command are cut after the last valid entry, which keeps every datagram
//! under [`MAX_DATAGRAM`] bytes for up to [`MAX_UDP_MAGNETS`] magnets (no fragmentation, no
//! splitting). Encoding and decoding work on fixed buffers: no allocation, as a board with lwIP
//! would do it.
//!
//! Only the codec lives here; the sockets are each side's.

use crate::contract::{Hello, Welcome, PROTOCOL_VERSION};
use crate::faults::FaultDirective;
use crate::layout::LAYOUT_HASH;
use crate::messages::{Command, ControllerSetup, MagnetSample, StateSample};
use crate::params::MAX_MAGNETS;
use iceoryx2::prelude::ZeroCopySend;
use std::mem::{offset_of, size_of};

#[cfg(not(target_endian = "little"))]
compile_error!("the wire format is the in-memory layout: little-endian targets only");

/// `b"MGLV"`, little-endian: the first four bytes of every datagram.
pub const DATAGRAM_MAGIC: u32 = u32::from_le_bytes(*b"MGLV");

/// No datagram is longer (bytes of UDP payload): under any Ethernet MTU with room for tunnels.
pub const MAX_DATAGRAM: usize = 1400;

/// The most magnets a sample may carry over UDP: 31 × 40 bytes with the rest fit in
/// [`MAX_DATAGRAM`] (the project's vehicles have 4 to 16).
pub const MAX_UDP_MAGNETS: usize = {
    let fixed = size_of::<DatagramHeader>() + offset_of!(StateSample, magnet);
    let n = (MAX_DATAGRAM - 1 - fixed) / size_of::<MagnetSample>();
    if n < MAX_MAGNETS {
        n
    } else {
        MAX_MAGNETS
    }
};

/// What a datagram carries (`DatagramHeader::kind`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u16)]
pub enum Kind {
    Hello = 1,
    Welcome = 2,
    Setup = 3,
    State = 4,
    Command = 5,
    Directive = 6,
}

impl Kind {
    pub const ALL: [Self; 6] = [
        Self::Hello,
        Self::Welcome,
        Self::Setup,
        Self::State,
        Self::Command,
        Self::Directive,
    ];

    pub fn code(self) -> u16 {
        self as u16
    }

    pub fn from_code(code: u16) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.code() == code)
    }

    /// The message it carries (a layout's name).
    pub fn payload(self) -> &'static str {
        match self {
            Self::Hello => "Hello",
            Self::Welcome => "Welcome",
            Self::Setup => "ControllerSetup",
            Self::State => "StateSample",
            Self::Command => "Command",
            Self::Directive => "FaultDirective",
        }
    }

    /// The constant's name in the contract.
    pub fn constant(self) -> &'static str {
        match self {
            Self::Hello => "UDP_HELLO",
            Self::Welcome => "UDP_WELCOME",
            Self::Setup => "UDP_SETUP",
            Self::State => "UDP_STATE",
            Self::Command => "UDP_COMMAND",
            Self::Directive => "UDP_DIRECTIVE",
        }
    }
}

/// The first 24 bytes of every datagram.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend)]
#[type_name("maglev::DatagramHeader")]
pub struct DatagramHeader {
    pub magic: u32,
    pub protocol: u32,
    pub layout_hash: u64,
    /// [`Kind`].
    pub kind: u16,
    /// Setup: how many directives the plant sent before it (a controller that holds fewer
    /// asks again); 0 otherwise.
    pub count: u16,
    /// Bytes of message after the header.
    pub length: u32,
}

pub const HEADER_LEN: usize = size_of::<DatagramHeader>();

/// Why a datagram was not taken.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum Malformed {
    #[error("shorter than its header")]
    Short,
    #[error("longer than {MAX_DATAGRAM} bytes")]
    Long,
    #[error("not a maglev datagram (magic)")]
    Magic,
    #[error("another layout hash or protocol version")]
    Layout,
    #[error("unknown kind")]
    Kind,
    #[error("its length disagrees with its header or its message")]
    Length,
}

/// A message type that travels in datagrams.
///
/// # Safety
/// `Self` is `#[repr(C)]`, has no padding (every byte is a field's) and every bit pattern of
/// its bytes is a valid value (integers and floats only): a checked test of [`crate::layout`]
/// ensures the first, the field types the second.
pub unsafe trait Wire: Copy + Default {
    const KIND: Kind;
    /// The bytes of it that travel: all, or up to the last valid per-magnet entry.
    fn wire_len(&self) -> usize {
        size_of::<Self>()
    }
    /// Whether `len` bytes are a whole message of this type (checked against its own count).
    fn valid_len(&self, len: usize) -> bool {
        len == self.wire_len()
    }
}

fn per_magnet_len(fixed: usize, each: usize, magnets: u32) -> usize {
    fixed + each * (magnets as usize).min(MAX_MAGNETS)
}

// SAFETY (all below): repr(C) structs of u32/u64/f64 fields without padding (checked by
// `sent_layouts_have_no_padding`).
unsafe impl Wire for Hello {
    const KIND: Kind = Kind::Hello;
}
unsafe impl Wire for Welcome {
    const KIND: Kind = Kind::Welcome;
}
unsafe impl Wire for ControllerSetup {
    const KIND: Kind = Kind::Setup;
}
unsafe impl Wire for FaultDirective {
    const KIND: Kind = Kind::Directive;
}
unsafe impl Wire for StateSample {
    const KIND: Kind = Kind::State;
    fn wire_len(&self) -> usize {
        per_magnet_len(
            offset_of!(StateSample, magnet),
            size_of::<MagnetSample>(),
            self.magnets,
        )
    }
    fn valid_len(&self, len: usize) -> bool {
        self.magnets as usize <= MAX_MAGNETS && len == self.wire_len()
    }
}
unsafe impl Wire for Command {
    const KIND: Kind = Kind::Command;
    fn wire_len(&self) -> usize {
        per_magnet_len(
            offset_of!(Command, voltage_v),
            size_of::<f64>(),
            self.magnets,
        )
    }
    fn valid_len(&self, len: usize) -> bool {
        self.magnets as usize <= MAX_MAGNETS && len == self.wire_len()
    }
}

fn bytes_of<T: Wire>(v: &T) -> &[u8] {
    // SAFETY: `Wire` types have no padding, so every byte is initialised.
    unsafe { std::slice::from_raw_parts((v as *const T).cast::<u8>(), size_of::<T>()) }
}

fn header_bytes(h: &DatagramHeader) -> [u8; HEADER_LEN] {
    let mut b = [0u8; HEADER_LEN];
    b[0..4].copy_from_slice(&h.magic.to_le_bytes());
    b[4..8].copy_from_slice(&h.protocol.to_le_bytes());
    b[8..16].copy_from_slice(&h.layout_hash.to_le_bytes());
    b[16..18].copy_from_slice(&h.kind.to_le_bytes());
    b[18..20].copy_from_slice(&h.count.to_le_bytes());
    b[20..24].copy_from_slice(&h.length.to_le_bytes());
    b
}

/// A datagram's worth of bytes.
pub type Buffer = [u8; MAX_DATAGRAM];

/// Writes `msg` as a datagram into `buf`; returns its length. `count`: see
/// [`DatagramHeader::count`].
pub fn encode<T: Wire>(msg: &T, count: u16, buf: &mut Buffer) -> usize {
    let len = msg.wire_len();
    let h = DatagramHeader {
        magic: DATAGRAM_MAGIC,
        protocol: PROTOCOL_VERSION,
        layout_hash: LAYOUT_HASH,
        kind: T::KIND.code(),
        count,
        length: len as u32,
    };
    buf[..HEADER_LEN].copy_from_slice(&header_bytes(&h));
    buf[HEADER_LEN..HEADER_LEN + len].copy_from_slice(&bytes_of(msg)[..len]);
    HEADER_LEN + len
}

/// Reads a datagram's header. The layout hash and protocol are checked unless it is a Hello
/// (whose own layout never changes, so that a controller of another layout can be told why it
/// is refused).
pub fn header(datagram: &[u8]) -> Result<(Kind, DatagramHeader), Malformed> {
    if datagram.len() < HEADER_LEN {
        return Err(Malformed::Short);
    }
    if datagram.len() > MAX_DATAGRAM {
        return Err(Malformed::Long);
    }
    let u32_at = |i: usize| u32::from_le_bytes(datagram[i..i + 4].try_into().expect("4 bytes"));
    let h = DatagramHeader {
        magic: u32_at(0),
        protocol: u32_at(4),
        layout_hash: u64::from_le_bytes(datagram[8..16].try_into().expect("8 bytes")),
        kind: u16::from_le_bytes([datagram[16], datagram[17]]),
        count: u16::from_le_bytes([datagram[18], datagram[19]]),
        length: u32_at(20),
    };
    if h.magic != DATAGRAM_MAGIC {
        return Err(Malformed::Magic);
    }
    let kind = Kind::from_code(h.kind).ok_or(Malformed::Kind)?;
    if kind != Kind::Hello && (h.layout_hash != LAYOUT_HASH || h.protocol != PROTOCOL_VERSION) {
        return Err(Malformed::Layout);
    }
    if h.length as usize != datagram.len() - HEADER_LEN {
        return Err(Malformed::Length);
    }
    Ok((kind, h))
}

/// The message of a datagram whose header said `T::KIND`; its length is checked against what
/// the message says of itself (a sample's or a command's magnet count).
pub fn decode<T: Wire>(datagram: &[u8]) -> Result<T, Malformed> {
    let body = &datagram[HEADER_LEN..];
    if body.len() > size_of::<T>() {
        return Err(Malformed::Length);
    }
    let mut v = T::default();
    // SAFETY: `Wire` types are valid for any bytes; at most `size_of::<T>()` are written.
    unsafe {
        std::ptr::copy_nonoverlapping(body.as_ptr(), (&mut v as *mut T).cast::<u8>(), body.len());
    }
    if v.valid_len(body.len()) {
        Ok(v)
    } else {
        Err(Malformed::Length)
    }
}

/// The length of each kind's datagram for `magnets` magnets: what docs/PROTOCOL.md tabulates.
pub fn datagram_len(kind: Kind, magnets: u32) -> usize {
    HEADER_LEN
        + match kind {
            Kind::Hello => size_of::<Hello>(),
            Kind::Welcome => size_of::<Welcome>(),
            Kind::Setup => size_of::<ControllerSetup>(),
            Kind::Directive => size_of::<FaultDirective>(),
            Kind::State => StateSample {
                magnets,
                ..StateSample::default()
            }
            .wire_len(),
            Kind::Command => Command {
                magnets,
                ..Command::default()
            }
            .wire_len(),
        }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::layout::layouts;

    #[test]
    fn sent_layouts_have_no_padding() {
        for l in layouts() {
            if Kind::ALL.iter().any(|k| k.payload() == l.name) || l.name == "DatagramHeader" {
                let fields: usize = l.fields.iter().map(|f| f.size).sum();
                assert_eq!(fields, l.size, "{} has padding", l.name);
            }
        }
        assert_eq!(HEADER_LEN, 24);
    }

    #[test]
    fn every_datagram_fits_for_the_magnets_udp_carries() {
        for k in Kind::ALL {
            assert!(
                datagram_len(k, MAX_UDP_MAGNETS as u32) < MAX_DATAGRAM,
                "{k:?}"
            );
        }
        if MAX_UDP_MAGNETS < MAX_MAGNETS {
            let over = datagram_len(Kind::State, MAX_UDP_MAGNETS as u32 + 1);
            assert!(over >= MAX_DATAGRAM, "{over}");
        }
    }

    #[test]
    fn a_sample_and_a_command_travel_cut_and_come_back_whole() {
        let mut s = StateSample {
            seq: 7,
            magnets: 3,
            t_sim_s: 0.5,
            ..StateSample::default()
        };
        s.magnet[2].gap_z_m = 0.01;
        s.magnet[3].gap_z_m = 99.0; // beyond the count: not sent
        let mut buf = [0u8; MAX_DATAGRAM];
        let n = encode(&s, 0, &mut buf);
        assert_eq!(n, datagram_len(Kind::State, 3));
        let (k, h) = header(&buf[..n]).unwrap();
        assert_eq!((k, h.length as usize), (Kind::State, n - HEADER_LEN));
        let back: StateSample = decode(&buf[..n]).unwrap();
        assert_eq!(back.magnet[2].gap_z_m, 0.01);
        assert_eq!(back.magnet[3].gap_z_m, 0.0);
        assert_eq!((back.seq, back.magnets, back.t_sim_s), (7, 3, 0.5));

        let mut c = Command {
            answers_seq: 7,
            magnets: 2,
            ..Command::default()
        };
        c.voltage_v[1] = -12.5;
        let n = encode(&c, 0, &mut buf);
        let back: Command = decode(&buf[..n]).unwrap();
        assert_eq!(back, c);
    }

    #[test]
    fn bad_datagrams_are_told_apart() {
        let mut buf = [0u8; MAX_DATAGRAM];
        let c = Command {
            magnets: 4,
            ..Command::default()
        };
        let n = encode(&c, 0, &mut buf);
        assert_eq!(header(&buf[..10]), Err(Malformed::Short));
        assert_eq!(header(&[0u8; MAX_DATAGRAM + 1]), Err(Malformed::Long));
        // Cut short, or one magnet claimed more than carried.
        let mut short = buf;
        short[20..24].copy_from_slice(&((n - HEADER_LEN - 8) as u32).to_le_bytes());
        assert_eq!(
            decode::<Command>(&short[..n - 8]),
            Err(Malformed::Length),
            "a command cut by a magnet"
        );
        assert_eq!(header(&buf[..n - 8]).err(), Some(Malformed::Length));
        let mut other = buf;
        other[8] ^= 1;
        assert_eq!(header(&other[..n]).err(), Some(Malformed::Layout));
        let mut kind = buf;
        kind[16] = 99;
        assert_eq!(header(&kind[..n]).err(), Some(Malformed::Kind));
        let mut magic = buf;
        magic[0] ^= 0xff;
        assert_eq!(header(&magic[..n]).err(), Some(Malformed::Magic));
        // A magnet count beyond the capacity.
        let mut many = buf;
        let at = HEADER_LEN + offset_of!(Command, magnets);
        many[at..at + 4].copy_from_slice(&1000u32.to_le_bytes());
        assert_eq!(decode::<Command>(&many[..n]), Err(Malformed::Length));
        // A Hello of another layout is still read, to be refused with the reason.
        let h = Hello {
            layout_hash: 1,
            ..Hello::new(0)
        };
        let n = encode(&h, 0, &mut buf);
        buf[8..16].copy_from_slice(&1u64.to_le_bytes());
        assert_eq!(header(&buf[..n]).unwrap().0, Kind::Hello);
        assert_eq!(decode::<Hello>(&buf[..n]).unwrap().layout_hash, 1);
    }
}
