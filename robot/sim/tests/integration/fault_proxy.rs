//! A fault-injecting TCP proxy for the link between the xArm driver and the emulator: one
//! listener for the command port and one for the report port, each connection forwarded to the
//! emulator by two pump threads. Faults are switched at run time: delay and seeded jitter per
//! chunk, answers written one byte at a time, the report stream stalled (the socket stays open,
//! nothing is forwarded), the connections open so far cut (both sockets shut down, as when a
//! cable is pulled and the stack notices) or black-holed (kept open, nothing forwarded either
//! way: a half-open link whose peer vanished). Connections made after a cut or a black hole pass
//! normally, so a driver that reconnects gets through.

use std::io::{Read, Write};
use std::net::{Shutdown, SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The faults in force.
#[derive(Clone, Debug, Default)]
pub(crate) struct Faults {
    /// Added to every forwarded chunk, both ways.
    pub delay: Duration,
    /// Up to this much more, drawn per chunk from the proxy's seeded RNG.
    pub jitter: Duration,
    /// Command answers written one byte at a time.
    pub split: bool,
    /// The report stream forwards nothing.
    pub stall_reports: bool,
    /// Connections numbered below this are cut.
    cut_below: u64,
    /// Connections numbered below this forward nothing.
    hole_below: u64,
}

struct Shared {
    faults: Mutex<Faults>,
    rng: Mutex<ChaCha8Rng>,
    stop: AtomicBool,
    next: AtomicU64,
}

/// A running proxy in front of an emulator.
pub(crate) struct FaultProxy {
    shared: Arc<Shared>,
    /// Where the driver connects for commands.
    pub command_addr: SocketAddr,
    /// Where the driver connects for reports.
    pub report_addr: SocketAddr,
}

#[derive(Clone, Copy, PartialEq)]
enum Port {
    Command,
    Report,
}

impl FaultProxy {
    /// Starts forwarding to the emulator's `command` and `report` ports; jitter draws from `seed`.
    pub(crate) fn start(command: SocketAddr, report: SocketAddr, seed: u64) -> FaultProxy {
        let shared = Arc::new(Shared {
            faults: Mutex::new(Faults::default()),
            rng: Mutex::new(ChaCha8Rng::seed_from_u64(seed)),
            stop: AtomicBool::new(false),
            next: AtomicU64::new(0),
        });
        let listen = |upstream: SocketAddr, port: Port| {
            let l = TcpListener::bind("127.0.0.1:0").unwrap();
            l.set_nonblocking(true).unwrap();
            let addr = l.local_addr().unwrap();
            let s = shared.clone();
            std::thread::spawn(move || accept(s, l, upstream, port));
            addr
        };
        let command_addr = listen(command, Port::Command);
        let report_addr = listen(report, Port::Report);
        FaultProxy {
            shared,
            command_addr,
            report_addr,
        }
    }

    /// Changes the faults.
    pub(crate) fn set(&self, f: impl FnOnce(&mut Faults)) {
        f(&mut self.shared.faults.lock().unwrap());
    }

    /// Cuts every connection open now.
    pub(crate) fn cut_existing(&self) {
        let n = self.shared.next.load(Ordering::SeqCst);
        self.set(|f| f.cut_below = n);
    }

    /// Black-holes every connection open now.
    pub(crate) fn black_hole_existing(&self) {
        let n = self.shared.next.load(Ordering::SeqCst);
        self.set(|f| f.hole_below = n);
    }
}

impl Drop for FaultProxy {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::SeqCst);
    }
}

fn accept(s: Arc<Shared>, l: TcpListener, upstream: SocketAddr, port: Port) {
    while !s.stop.load(Ordering::SeqCst) {
        match l.accept() {
            Ok((client, _)) => {
                let Ok(server) = TcpStream::connect(upstream) else {
                    continue;
                };
                let id = s.next.fetch_add(1, Ordering::SeqCst);
                for (from, to, answers) in [
                    (
                        client.try_clone().unwrap(),
                        server.try_clone().unwrap(),
                        false,
                    ),
                    (server, client, true),
                ] {
                    let s = s.clone();
                    std::thread::spawn(move || pump(s, id, port, from, to, answers));
                }
            }
            Err(_) => std::thread::sleep(Duration::from_millis(5)),
        }
    }
}

/// Forwards `from` to `to` under the faults; `answers` is the direction towards the driver.
fn pump(
    s: Arc<Shared>,
    id: u64,
    port: Port,
    mut from: TcpStream,
    mut to: TcpStream,
    answers: bool,
) {
    let _ = from.set_read_timeout(Some(Duration::from_millis(10)));
    let _ = to.set_nodelay(true);
    let mut buf = [0u8; 4096];
    let close = |a: &TcpStream, b: &TcpStream| {
        let _ = a.shutdown(Shutdown::Both);
        let _ = b.shutdown(Shutdown::Both);
    };
    loop {
        let f = s.faults.lock().unwrap().clone();
        if s.stop.load(Ordering::SeqCst) || id < f.cut_below {
            return close(&from, &to);
        }
        let n = match from.read(&mut buf) {
            Ok(0) => return close(&from, &to),
            Ok(n) => n,
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) =>
            {
                continue;
            }
            Err(_) => return close(&from, &to),
        };
        if id < f.hole_below || (port == Port::Report && f.stall_reports) {
            continue;
        }
        let mut wait = f.delay;
        if !f.jitter.is_zero() {
            let j = s.rng.lock().unwrap().random_range(0.0..1.0);
            wait += f.jitter.mul_f64(j);
        }
        if !wait.is_zero() {
            std::thread::sleep(wait);
        }
        let sent = if f.split && answers && port == Port::Command {
            buf[..n].iter().try_for_each(|b| {
                to.write_all(std::slice::from_ref(b))?;
                std::thread::sleep(Duration::from_micros(200));
                Ok::<(), std::io::Error>(())
            })
        } else {
            to.write_all(&buf[..n])
        };
        if sent.is_err() {
            return close(&from, &to);
        }
    }
}
