//! A Linux `AF_PACKET` raw socket bound to one interface for EtherType 0x88A4 (packet(7)):
//! the emulator's end of the wire. Needs `CAP_NET_RAW`.
//!
//! Frames this host sends on the interface are looped back to packet sockets
//! (`PACKET_OUTGOING`); [`RawSocket::recv`] skips them, so the emulator never answers its
//! own replies.

use std::ffi::CString;
use std::io;
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::time::Duration;

use crate::frame::ETHERTYPE_ETHERCAT;

/// What went wrong with the raw socket.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SocketError {
    /// The interface name is not a valid C string or names no interface.
    #[error("no network interface {interface:?}")]
    NoSuchInterface {
        /// The name given.
        interface: String,
    },
    /// `socket(AF_PACKET, SOCK_RAW, ...)` failed (often: not root / no CAP_NET_RAW).
    #[error("opening a raw socket for {interface}: {source}")]
    Open {
        /// The interface.
        interface: String,
        /// The OS error.
        source: io::Error,
    },
    /// `bind` to the interface failed.
    #[error("binding the raw socket to {interface}: {source}")]
    Bind {
        /// The interface.
        interface: String,
        /// The OS error.
        source: io::Error,
    },
    /// `poll` or `recvfrom` failed.
    #[error("receiving: {0}")]
    Receive(io::Error),
    /// `send` failed or sent part of the frame.
    #[error("sending: {0}")]
    Send(io::Error),
}

/// A raw socket receiving and sending EtherCAT frames on one interface.
#[derive(Debug)]
pub struct RawSocket {
    fd: OwnedFd,
}

impl RawSocket {
    /// Opens a raw socket for EtherType 0x88A4 bound to `interface`.
    ///
    /// # Errors
    /// [`SocketError`] when the interface does not exist or the socket cannot be opened or
    /// bound (without `CAP_NET_RAW`, `Open` with `EPERM`).
    pub fn open(interface: &str) -> Result<RawSocket, SocketError> {
        let no_such = || SocketError::NoSuchInterface {
            interface: interface.to_string(),
        };
        let name = CString::new(interface).map_err(|_| no_such())?;
        // SAFETY: `name` is a valid NUL-terminated string that outlives the call.
        let index = unsafe { libc::if_nametoindex(name.as_ptr()) };
        if index == 0 {
            return Err(no_such());
        }
        let protocol = ETHERTYPE_ETHERCAT.to_be();
        // SAFETY: plain system call with constant arguments; the result is checked.
        let fd = unsafe { libc::socket(libc::AF_PACKET, libc::SOCK_RAW, i32::from(protocol)) };
        if fd < 0 {
            return Err(SocketError::Open {
                interface: interface.to_string(),
                source: io::Error::last_os_error(),
            });
        }
        // SAFETY: `fd` was just returned by socket(2) and is owned by nothing else.
        let fd = unsafe { OwnedFd::from_raw_fd(fd) };
        // SAFETY: sockaddr_ll is plain old data; all-zero is a valid value.
        let mut address: libc::sockaddr_ll = unsafe { std::mem::zeroed() };
        address.sll_family = libc::AF_PACKET as u16;
        address.sll_protocol = protocol;
        address.sll_ifindex = index as i32;
        // SAFETY: `address` is a fully initialised sockaddr_ll and the length passed is its
        // size; `fd` is an open socket.
        let bound = unsafe {
            libc::bind(
                fd.as_raw_fd(),
                (&raw const address).cast::<libc::sockaddr>(),
                std::mem::size_of::<libc::sockaddr_ll>() as libc::socklen_t,
            )
        };
        if bound != 0 {
            return Err(SocketError::Bind {
                interface: interface.to_string(),
                source: io::Error::last_os_error(),
            });
        }
        Ok(RawSocket { fd })
    }

    /// Waits up to `timeout` for a frame from another host and copies it into `buf`.
    /// `Ok(None)` when none came (or the wait was interrupted by a signal); frames longer
    /// than `buf` are truncated.
    ///
    /// # Errors
    /// [`SocketError::Receive`] when poll(2) or recvfrom(2) fails.
    pub fn recv(&self, buf: &mut [u8], timeout: Duration) -> Result<Option<usize>, SocketError> {
        let mut pollfd = libc::pollfd {
            fd: self.fd.as_raw_fd(),
            events: libc::POLLIN,
            revents: 0,
        };
        let timeout_ms = timeout.as_millis().min(i32::MAX as u128) as i32;
        // SAFETY: `pollfd` is one valid pollfd, and 1 is the count passed.
        let ready = unsafe { libc::poll(&raw mut pollfd, 1, timeout_ms) };
        if ready < 0 {
            let error = io::Error::last_os_error();
            return match error.kind() {
                io::ErrorKind::Interrupted => Ok(None),
                _ => Err(SocketError::Receive(error)),
            };
        }
        if ready == 0 {
            return Ok(None);
        }
        // SAFETY: sockaddr_ll is plain old data; all-zero is a valid value.
        let mut from: libc::sockaddr_ll = unsafe { std::mem::zeroed() };
        let mut from_len = std::mem::size_of::<libc::sockaddr_ll>() as libc::socklen_t;
        // SAFETY: `buf` is valid for `buf.len()` writable bytes, `from`/`from_len` describe a
        // writable sockaddr_ll; MSG_DONTWAIT since poll said a frame is ready.
        let received = unsafe {
            libc::recvfrom(
                self.fd.as_raw_fd(),
                buf.as_mut_ptr().cast(),
                buf.len(),
                libc::MSG_DONTWAIT,
                (&raw mut from).cast::<libc::sockaddr>(),
                &raw mut from_len,
            )
        };
        if received < 0 {
            let error = io::Error::last_os_error();
            return match error.kind() {
                io::ErrorKind::Interrupted | io::ErrorKind::WouldBlock => Ok(None),
                _ => Err(SocketError::Receive(error)),
            };
        }
        if from.sll_pkttype == libc::PACKET_OUTGOING {
            // Our own reply, looped back.
            return Ok(None);
        }
        Ok(Some(received as usize))
    }

    /// Sends one whole Ethernet frame.
    ///
    /// # Errors
    /// [`SocketError::Send`] when send(2) fails or sends only part of the frame.
    pub fn send(&self, frame: &[u8]) -> Result<(), SocketError> {
        // SAFETY: `frame` is valid for `frame.len()` readable bytes; `fd` is a bound socket.
        let sent =
            unsafe { libc::send(self.fd.as_raw_fd(), frame.as_ptr().cast(), frame.len(), 0) };
        if sent < 0 {
            return Err(SocketError::Send(io::Error::last_os_error()));
        }
        if sent as usize != frame.len() {
            return Err(SocketError::Send(io::Error::new(
                io::ErrorKind::WriteZero,
                format!("sent {sent} of {} bytes", frame.len()),
            )));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_unknown_interface_is_named() {
        let error = RawSocket::open("exo-no-such0").unwrap_err();
        assert_eq!(error.to_string(), "no network interface \"exo-no-such0\"");
        assert!(matches!(
            RawSocket::open("bad\0name"),
            Err(SocketError::NoSuchInterface { .. })
        ));
    }
}
