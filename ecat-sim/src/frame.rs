//! EtherCAT frames as they travel on the wire, parsed where they lie so that the segment can
//! answer them in place, as an ESC does (ETG.1000.4 5.2 and 5.3).
//!
//! ```text
//! Ethernet header (14)  | EtherCAT header (2)       | datagram 1 | datagram 2 | ...
//! dst(6) src(6) 0x88A4  | length:11 res:1 type:4    |
//!
//! datagram: cmd(1) idx(1) address(4) length:11 res:3 circulating:1 more:1 irq(2) data(n) wkc(2)
//! ```
//!
//! All fields are little-endian except the EtherType.

/// EtherType of EtherCAT frames (ETG.1000.4 5.2).
pub const ETHERTYPE_ETHERCAT: u16 = 0x88A4;

/// Length of the Ethernet header (no VLAN tag).
pub const ETHERNET_HEADER_BYTES: usize = 14;

/// Length of the EtherCAT frame header.
pub const ETHERCAT_HEADER_BYTES: usize = 2;

/// Length of a datagram header (command to IRQ).
pub const DATAGRAM_HEADER_BYTES: usize = 10;

/// Length of a datagram's working counter.
pub const WKC_BYTES: usize = 2;

/// EtherCAT header type of DL PDUs (datagrams), ETG.1000.4 Table 12.
const TYPE_DLPDU: u16 = 0x1;

/// Datagram commands, ETG.1000.4 Table 14 (command code in the first byte of a datagram).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum Command {
    /// No operation: the SubDevices ignore the datagram.
    Nop = 0,
    /// Auto-increment physical read.
    Aprd = 1,
    /// Auto-increment physical write.
    Apwr = 2,
    /// Auto-increment physical read-write.
    Aprw = 3,
    /// Configured-address physical read.
    Fprd = 4,
    /// Configured-address physical write.
    Fpwr = 5,
    /// Configured-address physical read-write.
    Fprw = 6,
    /// Broadcast read (the data of all SubDevices ORed).
    Brd = 7,
    /// Broadcast write.
    Bwr = 8,
    /// Broadcast read-write.
    Brw = 9,
    /// Logical memory read.
    Lrd = 10,
    /// Logical memory write.
    Lwr = 11,
    /// Logical memory read-write.
    Lrw = 12,
    /// Auto-increment physical read, multiple write.
    Armw = 13,
    /// Configured-address physical read, multiple write.
    Frmw = 14,
}

impl Command {
    /// The command of a command code, `None` for a reserved code.
    pub fn from_code(code: u8) -> Option<Command> {
        Some(match code {
            0 => Command::Nop,
            1 => Command::Aprd,
            2 => Command::Apwr,
            3 => Command::Aprw,
            4 => Command::Fprd,
            5 => Command::Fpwr,
            6 => Command::Fprw,
            7 => Command::Brd,
            8 => Command::Bwr,
            9 => Command::Brw,
            10 => Command::Lrd,
            11 => Command::Lwr,
            12 => Command::Lrw,
            13 => Command::Armw,
            14 => Command::Frmw,
            _ => return None,
        })
    }
}

/// Why a frame is not an EtherCAT frame this segment can answer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum FrameError {
    /// Shorter than the Ethernet and EtherCAT headers.
    #[error("frame of {len_bytes} bytes is shorter than the Ethernet and EtherCAT headers")]
    TooShort {
        /// Length of the frame, bytes.
        len_bytes: usize,
    },
    /// Not EtherType 0x88A4.
    #[error("EtherType {ethertype:#06x} is not EtherCAT (0x88a4)")]
    NotEtherCat {
        /// EtherType found.
        ethertype: u16,
    },
    /// The EtherCAT header's type is not 1 (DL PDUs).
    #[error("EtherCAT header type {type_code} is not 1 (datagrams)")]
    UnsupportedType {
        /// Type field found.
        type_code: u8,
    },
    /// The EtherCAT header announces more bytes than the frame holds.
    #[error("EtherCAT header announces {announced_bytes} bytes, the frame holds {available_bytes}")]
    LengthMismatch {
        /// Length in the EtherCAT header.
        announced_bytes: usize,
        /// Bytes after the EtherCAT header.
        available_bytes: usize,
    },
    /// A datagram runs past the end of the EtherCAT payload.
    #[error("datagram {datagram} runs past the end of the frame")]
    DatagramOverrun {
        /// Index of the datagram in the frame, from 0.
        datagram: usize,
    },
    /// A datagram carries a reserved command code.
    #[error("datagram {datagram} has the reserved command code {code}")]
    UnknownCommand {
        /// Index of the datagram in the frame, from 0.
        datagram: usize,
        /// Command code found.
        code: u8,
    },
}

/// Where one datagram lies in a frame, and its header fields.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Datagram {
    /// The command.
    pub command: Command,
    /// The index the MainDevice gave it (ethercrab matches replies by the first one's).
    pub index: u8,
    /// The address field: position or station address in the low word and register
    /// offset in the high word for physical commands, the 32-bit logical address for logical
    /// ones.
    pub address: [u8; 4],
    /// Length of the data, bytes.
    pub data_len: usize,
    /// The circulating-frame flag.
    pub circulating: bool,
    /// More datagrams follow this one.
    pub more_follows: bool,
    /// The IRQ field.
    pub irq: u16,
    /// Offset of the datagram header in the frame.
    pub header_offset: usize,
}

impl Datagram {
    /// Offset of the datagram's data in the frame.
    pub fn data_offset(&self) -> usize {
        self.header_offset + DATAGRAM_HEADER_BYTES
    }

    /// Offset of the datagram's working counter in the frame.
    pub fn wkc_offset(&self) -> usize {
        self.data_offset() + self.data_len
    }

    /// The address field as a position or station address (ADP, low word).
    pub fn adp(&self) -> u16 {
        u16::from_le_bytes([self.address[0], self.address[1]])
    }

    /// The address field as a register offset (ADO, high word).
    pub fn ado(&self) -> u16 {
        u16::from_le_bytes([self.address[2], self.address[3]])
    }

    /// The address field as a logical address.
    pub fn logical_address(&self) -> u32 {
        u32::from_le_bytes(self.address)
    }
}

/// The datagrams of an EtherCAT frame (Ethernet header included), in frame order.
///
/// # Errors
/// [`FrameError`] when the frame is not an EtherCAT frame of datagrams or is truncated.
pub fn parse(frame: &[u8]) -> Result<Vec<Datagram>, FrameError> {
    let payload_start = ETHERNET_HEADER_BYTES + ETHERCAT_HEADER_BYTES;
    if frame.len() < payload_start {
        return Err(FrameError::TooShort {
            len_bytes: frame.len(),
        });
    }
    let ethertype = u16::from_be_bytes([frame[12], frame[13]]);
    if ethertype != ETHERTYPE_ETHERCAT {
        return Err(FrameError::NotEtherCat { ethertype });
    }
    let header = u16::from_le_bytes([frame[14], frame[15]]);
    let type_code = (header >> 12) as u8;
    if u16::from(type_code) != TYPE_DLPDU {
        return Err(FrameError::UnsupportedType { type_code });
    }
    let announced_bytes = usize::from(header & 0x07FF);
    let available_bytes = frame.len() - payload_start;
    if announced_bytes > available_bytes {
        return Err(FrameError::LengthMismatch {
            announced_bytes,
            available_bytes,
        });
    }
    let end = payload_start + announced_bytes;
    let mut datagrams = Vec::new();
    let mut offset = payload_start;
    while offset < end {
        let datagram = datagrams.len();
        if offset + DATAGRAM_HEADER_BYTES + WKC_BYTES > end {
            return Err(FrameError::DatagramOverrun { datagram });
        }
        let code = frame[offset];
        let command =
            Command::from_code(code).ok_or(FrameError::UnknownCommand { datagram, code })?;
        let flags = u16::from_le_bytes([frame[offset + 6], frame[offset + 7]]);
        let parsed = Datagram {
            command,
            index: frame[offset + 1],
            address: [
                frame[offset + 2],
                frame[offset + 3],
                frame[offset + 4],
                frame[offset + 5],
            ],
            data_len: usize::from(flags & 0x07FF),
            circulating: flags & (1 << 14) != 0,
            more_follows: flags & (1 << 15) != 0,
            irq: u16::from_le_bytes([frame[offset + 8], frame[offset + 9]]),
            header_offset: offset,
        };
        if parsed.wkc_offset() + WKC_BYTES > end {
            return Err(FrameError::DatagramOverrun { datagram });
        }
        offset = parsed.wkc_offset() + WKC_BYTES;
        datagrams.push(parsed);
        if !parsed.more_follows {
            break;
        }
    }
    Ok(datagrams)
}

/// The working counter of `datagram` in `frame`.
pub fn wkc(frame: &[u8], datagram: &Datagram) -> u16 {
    let at = datagram.wkc_offset();
    u16::from_le_bytes([frame[at], frame[at + 1]])
}

/// Sets the working counter of `datagram` in `frame`.
pub fn set_wkc(frame: &mut [u8], datagram: &Datagram, wkc: u16) {
    let at = datagram.wkc_offset();
    frame[at..at + WKC_BYTES].copy_from_slice(&wkc.to_le_bytes());
}

/// Sets the position/station field (ADP) of `datagram` in `frame`, as auto-increment
/// addressing leaves it after each SubDevice.
pub fn set_adp(frame: &mut [u8], datagram: &Datagram, adp: u16) {
    let at = datagram.header_offset + 2;
    frame[at..at + 2].copy_from_slice(&adp.to_le_bytes());
}

/// Turns a frame around as the first SubDevice sends it back: the source MAC gets the
/// locally-administered bit (ETG.1000.4: the ESC's port 0 sets bit 1 of the first source
/// address byte on the way back), so the MainDevice can tell its own frames from replies.
pub fn mark_returned(frame: &mut [u8]) {
    frame[6] |= 0x02;
}

/// Builds an EtherCAT frame of `datagrams` (command, index, address, data), working
/// counters zero, from the MainDevice's source address `10:10:10:10:10:10` to broadcast.
/// For tests and tools.
pub fn build(datagrams: &[(Command, u8, [u8; 4], &[u8])]) -> Vec<u8> {
    let mut frame = vec![0xFF; 6];
    frame.extend_from_slice(&[0x10; 6]);
    frame.extend_from_slice(&ETHERTYPE_ETHERCAT.to_be_bytes());
    let payload: usize = datagrams
        .iter()
        .map(|(_, _, _, data)| DATAGRAM_HEADER_BYTES + data.len() + WKC_BYTES)
        .sum();
    frame.extend_from_slice(&((payload as u16 & 0x07FF) | (TYPE_DLPDU << 12)).to_le_bytes());
    for (i, (command, index, address, data)) in datagrams.iter().enumerate() {
        frame.push(*command as u8);
        frame.push(*index);
        frame.extend_from_slice(address);
        let more = if i + 1 < datagrams.len() { 1 << 15 } else { 0 };
        frame.extend_from_slice(&((data.len() as u16 & 0x07FF) | more).to_le_bytes());
        frame.extend_from_slice(&0u16.to_le_bytes());
        frame.extend_from_slice(data);
        frame.extend_from_slice(&0u16.to_le_bytes());
    }
    frame
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_built_frame_parses_back() {
        let frame = build(&[
            (Command::Brd, 0x01, [0, 0, 0, 0], &[0]),
            (Command::Fprd, 0x02, [0x00, 0x10, 0x30, 0x01], &[0, 0]),
        ]);
        let datagrams = parse(&frame).unwrap();
        assert_eq!(datagrams.len(), 2);
        assert_eq!(datagrams[0].command, Command::Brd);
        assert!(datagrams[0].more_follows);
        assert_eq!(datagrams[1].command, Command::Fprd);
        assert_eq!(datagrams[1].index, 0x02);
        assert_eq!(datagrams[1].adp(), 0x1000);
        assert_eq!(datagrams[1].ado(), 0x0130);
        assert_eq!(datagrams[1].data_len, 2);
        assert!(!datagrams[1].more_follows);
        assert_eq!(wkc(&frame, &datagrams[1]), 0);
    }

    /// ethercrab's BRD of register 0x0000 as it leaves the MainDevice: one datagram of one
    /// byte, index 0 (bytes as ethercrab 0.7.1 packs them: `PduHeader` then data then WKC).
    #[test]
    fn golden_brd_of_the_type_register() {
        let mut frame = vec![0xFF; 6];
        frame.extend_from_slice(&[0x10; 6]);
        frame.extend_from_slice(&[0x88, 0xA4, 0x0D, 0x10]);
        frame.extend_from_slice(&[0x07, 0x00, 0, 0, 0, 0, 0x01, 0x00, 0, 0, 0x00, 0, 0]);
        let datagrams = parse(&frame).unwrap();
        assert_eq!(datagrams.len(), 1);
        assert_eq!(datagrams[0].command, Command::Brd);
        assert_eq!(datagrams[0].data_len, 1);
        let mut reply = frame.clone();
        set_wkc(&mut reply, &datagrams[0], 6);
        mark_returned(&mut reply);
        assert_eq!(&reply[6..12], &[0x12, 0x10, 0x10, 0x10, 0x10, 0x10]);
        assert_eq!(&reply[reply.len() - 2..], &[6, 0]);
    }

    #[test]
    fn truncated_and_foreign_frames_are_refused() {
        assert_eq!(parse(&[0; 10]), Err(FrameError::TooShort { len_bytes: 10 }));
        let mut ip = build(&[(Command::Nop, 0, [0; 4], &[])]);
        ip[12] = 0x08;
        ip[13] = 0x00;
        assert_eq!(
            parse(&ip),
            Err(FrameError::NotEtherCat { ethertype: 0x0800 })
        );
        let mut short = build(&[(Command::Fprd, 0, [0; 4], &[0; 4])]);
        short.truncate(short.len() - 3);
        assert!(matches!(
            parse(&short),
            Err(FrameError::LengthMismatch { .. })
        ));
        let mut reserved = build(&[(Command::Nop, 0, [0; 4], &[])]);
        reserved[16] = 0x20;
        assert_eq!(
            parse(&reserved),
            Err(FrameError::UnknownCommand {
                datagram: 0,
                code: 0x20
            })
        );
    }

    #[test]
    fn minimum_size_padding_after_the_datagrams_is_ignored() {
        let mut frame = build(&[(Command::Brd, 3, [0; 4], &[0, 0])]);
        frame.resize(60, 0);
        let datagrams = parse(&frame).unwrap();
        assert_eq!(datagrams.len(), 1);
    }
}
