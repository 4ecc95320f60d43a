//! An `AF_PACKET` raw socket bound to one interface for EtherType 0x88A4: whole Ethernet
//! frames in and out, non-blocking, with a bounded wait. Nothing here allocates after
//! [`RawSocket::open`].

use std::ffi::CString;
use std::fs::File;
use std::io;
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::os::unix::fs::FileExt;
use std::time::Duration;

/// The EtherType of EtherCAT frames (ETG.1000.4 sec. 5.1).
pub const ETHERCAT_ETHERTYPE: u16 = 0x88A4;

/// A raw socket on one network interface that sees EtherCAT frames only.
#[derive(Debug)]
pub struct RawSocket {
    fd: OwnedFd,
    /// `/sys/class/net/IF/carrier`, opened once: read again at offset 0 it tells the link's
    /// state now, without allocating.
    carrier: Option<File>,
}

impl RawSocket {
    /// Opens and binds the socket on `interface`.
    ///
    /// # Errors
    /// When the interface does not exist, or the process may not open raw sockets
    /// (`CAP_NET_RAW`).
    pub fn open(interface: &str) -> io::Result<RawSocket> {
        let name = CString::new(interface)
            .map_err(|_| io::Error::new(io::ErrorKind::InvalidInput, "NUL in interface name"))?;
        // SAFETY: `name` is a valid NUL-terminated string for the duration of the call.
        let index = unsafe { libc::if_nametoindex(name.as_ptr()) };
        if index == 0 {
            return Err(io::Error::last_os_error());
        }
        let protocol = ETHERCAT_ETHERTYPE.to_be();
        // SAFETY: plain system call with constant arguments; the result is checked.
        let raw = unsafe {
            libc::socket(
                libc::AF_PACKET,
                libc::SOCK_RAW | libc::SOCK_NONBLOCK | libc::SOCK_CLOEXEC,
                i32::from(protocol),
            )
        };
        if raw < 0 {
            return Err(io::Error::last_os_error());
        }
        // SAFETY: `raw` is a socket just opened and owned by nobody else.
        let fd = unsafe { OwnedFd::from_raw_fd(raw) };
        // SAFETY: `sockaddr_ll` is plain data for which all zero bytes is a valid value.
        let mut address: libc::sockaddr_ll = unsafe { std::mem::zeroed() };
        address.sll_family = libc::AF_PACKET as u16;
        address.sll_protocol = protocol;
        address.sll_ifindex = index as i32;
        // SAFETY: `address` is a valid `sockaddr_ll` and the length passed is its size.
        let bound = unsafe {
            libc::bind(
                fd.as_raw_fd(),
                (&raw const address).cast(),
                std::mem::size_of::<libc::sockaddr_ll>() as libc::socklen_t,
            )
        };
        if bound < 0 {
            return Err(io::Error::last_os_error());
        }
        let carrier = File::open(format!("/sys/class/net/{interface}/carrier")).ok();
        Ok(RawSocket { fd, carrier })
    }

    /// Whether the link has a carrier (`None` when the system does not say).
    pub fn has_carrier(&self) -> Option<bool> {
        let mut byte = [0u8; 1];
        // A down interface refuses the read (EINVAL): no carrier either.
        match self.carrier.as_ref()?.read_at(&mut byte, 0) {
            Ok(1) => Some(byte[0] == b'1'),
            Ok(_) => None,
            Err(_) => Some(false),
        }
    }

    /// Sends one whole Ethernet frame; the bytes sent.
    ///
    /// # Errors
    /// The system call's error (e.g. `ENETDOWN` when the interface is down).
    pub fn send(&self, frame: &[u8]) -> io::Result<usize> {
        // SAFETY: the pointer and length describe `frame`, which outlives the call.
        let sent =
            unsafe { libc::send(self.fd.as_raw_fd(), frame.as_ptr().cast(), frame.len(), 0) };
        if sent < 0 {
            Err(io::Error::last_os_error())
        } else {
            Ok(sent as usize)
        }
    }

    /// Receives one frame from the wire into `buffer` if one is waiting; `None` when none
    /// is. Frames this host sent are looped back to packet sockets (packet(7),
    /// `PACKET_OUTGOING`): they are skipped, so a peer never reads its own frames.
    ///
    /// # Errors
    /// The system call's error.
    pub fn receive(&self, buffer: &mut [u8]) -> io::Result<Option<usize>> {
        loop {
            // SAFETY: `sockaddr_ll` is plain data for which all zero bytes is a valid value.
            let mut from: libc::sockaddr_ll = unsafe { std::mem::zeroed() };
            let mut from_len = std::mem::size_of::<libc::sockaddr_ll>() as libc::socklen_t;
            // SAFETY: the pointer and length describe `buffer`, writable for the call;
            // `from` and `from_len` describe a writable `sockaddr_ll`.
            let received = unsafe {
                libc::recvfrom(
                    self.fd.as_raw_fd(),
                    buffer.as_mut_ptr().cast(),
                    buffer.len(),
                    libc::MSG_DONTWAIT,
                    (&raw mut from).cast::<libc::sockaddr>(),
                    &raw mut from_len,
                )
            };
            if received < 0 {
                let error = io::Error::last_os_error();
                return match error.kind() {
                    io::ErrorKind::WouldBlock | io::ErrorKind::Interrupted => Ok(None),
                    _ => Err(error),
                };
            }
            if from.sll_pkttype != libc::PACKET_OUTGOING {
                return Ok(Some(received as usize));
            }
        }
    }

    /// Waits until a frame can be received or `timeout` has passed; whether one can.
    ///
    /// # Errors
    /// The system call's error (an interrupted wait is reported as "not readable").
    pub fn wait_readable(&self, timeout: Duration) -> io::Result<bool> {
        let mut poll = libc::pollfd {
            fd: self.fd.as_raw_fd(),
            events: libc::POLLIN,
            revents: 0,
        };
        let spec = libc::timespec {
            tv_sec: timeout.as_secs() as libc::time_t,
            tv_nsec: libc::c_long::from(timeout.subsec_nanos() as i32),
        };
        // SAFETY: one valid `pollfd`, a valid timespec and no signal mask.
        let ready = unsafe { libc::ppoll(&raw mut poll, 1, &raw const spec, std::ptr::null()) };
        if ready < 0 {
            let error = io::Error::last_os_error();
            return if error.kind() == io::ErrorKind::Interrupted {
                Ok(false)
            } else {
                Err(error)
            };
        }
        Ok(ready > 0 && poll.revents & libc::POLLIN != 0)
    }
}
