//! `exo-ecat-sim`: answers EtherCAT frames on a network interface as the segment of a rig
//! file's `[[bus.subdevices]]`, with the rig's `[sim]` plant behind the terminals.
//!
//! ```text
//! exo-ecat-sim --iface IF --rig RIG.toml [--set KEY=VALUE]... [--fault FAULT]...
//! ```
//!
//! Prints `exo-ecat-sim: ready on IF (N SubDevices)` on stdout once it answers, and a
//! summary on stderr when SIGTERM or SIGINT ends it.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use clap::Parser;
use exo_drivers::ethercat::RawSocket;
use exo_ecat_sim::{Answer, Fault, Segment};
use exo_rig::{BusConfig, Rig};

/// Command line.
#[derive(Debug, Parser)]
#[command(
    name = "exo-ecat-sim",
    about = "Emulate a rig's EtherCAT segment on a network interface, its [sim] plant behind it"
)]
struct Args {
    /// Network interface to answer on (e.g. one end of a veth pair).
    #[arg(long = "iface", value_name = "IF")]
    interface: String,
    /// Rig file: its [[bus.subdevices]] are the segment, its [sim] the plant.
    #[arg(long, value_name = "RIG.toml")]
    rig: PathBuf,
    /// Override a rig key, as exod's --set (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    overrides: Vec<String>,
    /// Inject a fault (repeatable): drop@N:M, wkc@N:M, leave-op@N:POS, link-down@N, estop@N,
    /// identity:POS:vendor|product|revision=VALUE.
    #[arg(long = "fault", value_name = "FAULT")]
    faults: Vec<String>,
}

static STOP: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_: libc::c_int) {
    STOP.store(true, Ordering::Relaxed);
}

fn install_signal_handlers() -> std::io::Result<()> {
    for signal in [libc::SIGTERM, libc::SIGINT] {
        // SAFETY: sigaction is plain old data; all-zero is a valid (empty) value.
        let mut action: libc::sigaction = unsafe { std::mem::zeroed() };
        action.sa_sigaction = on_signal as *const () as libc::sighandler_t;
        // No SA_RESTART: poll returns EINTR and the loop sees STOP at once.
        action.sa_flags = 0;
        // SAFETY: `action` is initialised, its handler only stores to an atomic
        // (async-signal-safe), and no old action is asked for.
        let result = unsafe { libc::sigaction(signal, &raw const action, std::ptr::null_mut()) };
        if result != 0 {
            return Err(std::io::Error::last_os_error());
        }
    }
    Ok(())
}

/// Takes `interface` down at once (`SIOCSIFFLAGS` without `IFF_UP`), so that the peer has
/// lost its carrier by the next frame it sends, as after a cable pull. `ip link set down`
/// in a child process took longer than the master's `max_bad_cycles` cycles on a loaded
/// machine, and the master then saw lost frames on a link that was still up.
fn set_link_down(interface: &str) {
    if let Err(error) = clear_up_flag(interface) {
        eprintln!("exo-ecat-sim: taking {interface} down: {error}");
    }
}

fn clear_up_flag(interface: &str) -> std::io::Result<()> {
    let name = interface.as_bytes();
    if name.len() >= libc::IFNAMSIZ {
        return Err(std::io::Error::from(std::io::ErrorKind::InvalidInput));
    }
    // SAFETY: a plain socket call; the descriptor is closed below.
    let fd = unsafe { libc::socket(libc::AF_INET, libc::SOCK_DGRAM, 0) };
    if fd < 0 {
        return Err(std::io::Error::last_os_error());
    }
    // SAFETY: `ifreq` is plain data, valid all zero.
    let mut request: libc::ifreq = unsafe { std::mem::zeroed() };
    for (to, from) in request.ifr_name.iter_mut().zip(name) {
        *to = *from as libc::c_char;
    }
    // SAFETY: `request` is an `ifreq` naming the interface; the calls read and write only
    // it, and `ifru_flags` is the member SIOCGIFFLAGS fills.
    let result = unsafe {
        if libc::ioctl(fd, libc::SIOCGIFFLAGS, &raw mut request) < 0 {
            -1
        } else {
            request.ifr_ifru.ifru_flags &= !(libc::IFF_UP as libc::c_short);
            libc::ioctl(fd, libc::SIOCSIFFLAGS, &raw const request)
        }
    };
    let error = (result < 0).then(std::io::Error::last_os_error);
    // SAFETY: `fd` is ours and not used after.
    unsafe { libc::close(fd) };
    error.map_or(Ok(()), Err)
}

fn run(args: Args) -> Result<(), String> {
    let rig = Rig::load(&args.rig, &args.overrides)
        .map_err(|errors| format!("{}: {errors}", args.rig.display()))?;
    let BusConfig::EtherCat(bus) = &rig.bus else {
        return Err(format!(
            "{}: [bus] kind is not \"ethercat\": exo-ecat-sim emulates EtherCAT segments only",
            args.rig.display()
        ));
    };
    let count = bus.subdevices.len();
    let faults = args
        .faults
        .iter()
        .map(|f| Fault::parse(f, count))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| e.to_string())?;
    let mut segment = Segment::new(&rig, &faults).map_err(|e| e.to_string())?;
    let socket = RawSocket::open(&args.interface)
        .map_err(|e| format!("opening a raw socket on {}: {e}", args.interface))?;
    install_signal_handlers().map_err(|e| format!("installing signal handlers: {e}"))?;

    println!(
        "exo-ecat-sim: ready on {} ({count} SubDevices)",
        args.interface
    );
    std::io::stdout()
        .flush()
        .map_err(|e| format!("stdout: {e}"))?;

    let mut buf = vec![0u8; 9018];
    let mut silent = false;
    while !STOP.load(Ordering::Relaxed) {
        if silent {
            // The link is down (injected): answer nothing, read nothing, wait for the signal.
            std::thread::sleep(Duration::from_millis(100));
            continue;
        }
        let readable = socket
            .wait_readable(Duration::from_millis(100))
            .map_err(|e| format!("receiving: {e}"))?;
        let Some(len) = (if readable {
            socket
                .receive(&mut buf)
                .map_err(|e| format!("receiving: {e}"))?
        } else {
            None
        }) else {
            continue;
        };
        let frame = &mut buf[..len];
        match segment.answer(frame) {
            Ok(Answer::Reply) => {
                let sent = socket.send(frame).map_err(|e| format!("sending: {e}"))?;
                if sent != frame.len() {
                    return Err(format!("sending: {sent} of {} bytes sent", frame.len()));
                }
            }
            Ok(Answer::Lost | Answer::Silent) => {}
            Ok(Answer::LinkDown) => {
                silent = true;
                set_link_down(&args.interface);
            }
            // Not an EtherCAT frame of datagrams: a real segment would not answer it either.
            Err(_) => {}
        }
    }
    let stats = segment.stats();
    eprintln!(
        "exo-ecat-sim: {} frames answered ({} cyclic received, {} lost, {} with a low working counter), {} faults injected",
        stats.frames_answered,
        stats.cyclic_frames,
        stats.frames_lost,
        stats.frames_low_wkc,
        stats.faults_injected
    );
    Ok(())
}

fn main() -> ExitCode {
    match run(Args::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("exo-ecat-sim: {message}");
            ExitCode::FAILURE
        }
    }
}
