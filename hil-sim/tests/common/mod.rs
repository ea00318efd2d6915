//! A flight process under test and the simulator's end of its link.

use guidance_core::fixtures::reference_plan;
use guidance_core::plan::{GuidanceLaw, NavSource};
use guidance_core::tg::TgSettings;
use hil_sim::{Channel, Names, SimPorts, TickRequest, TickResponse};
use std::process::{Child, Command};
use std::time::{Duration, Instant};

/// A running flight process with the reference fixture plan.
pub struct Flight {
    pub session: u64,
    pub ports: SimPorts,
    /// Keeps the node (and so the ports) alive.
    _channel: Channel,
    pub child: Child,
}

impl Flight {
    /// Start one under a prefix of its own; `timeout_ms` of silence ends it.
    pub fn start(tag: &str, timeout_ms: u64) -> Flight {
        let names = Names { prefix: format!("gct{}{tag}_", std::process::id()), root: format!("/tmp/gct{}", std::process::id()) };
        std::fs::create_dir_all(&names.root).unwrap();
        let plan = reference_plan(GuidanceLaw::Target(TgSettings::default()), NavSource::GroundFix);
        let mut buf = vec![0u8; 1 << 17];
        let file = format!("{}/{tag}.gcpl", names.root);
        std::fs::write(&file, plan.encode(&mut buf).unwrap()).unwrap();
        let channel = Channel::open(&names, "test-simulator").unwrap();
        let ports = channel.sim_ports().unwrap();
        let session = 7;
        let child = Command::new(env!("CARGO_BIN_EXE_hil-sim"))
            .args([
                "--plan",
                &file,
                "--prefix",
                &names.prefix,
                "--root",
                &names.root,
                "--session",
                "7",
                "--timeout-ms",
                &timeout_ms.to_string(),
            ])
            .spawn()
            .unwrap();
        let t0 = Instant::now();
        while channel.servers() == 0 {
            assert!(t0.elapsed() < Duration::from_secs(10), "the flight process did not come up");
            std::thread::sleep(Duration::from_millis(1));
        }
        Flight { session, ports, _channel: channel, child }
    }

    /// One round trip.
    pub fn call(&self, req: TickRequest) -> TickResponse {
        let pending = self.ports.client.send_copy(req).unwrap();
        self.ports.wake_flight.notify().unwrap();
        let t0 = Instant::now();
        loop {
            if let Some(r) = pending.receive().unwrap() {
                return *r;
            }
            assert!(t0.elapsed() < Duration::from_secs(10), "no reply");
            let _ = self.ports.woken.timed_wait(|_| {}, Duration::from_millis(20));
        }
    }

    /// Wait for the process to exit; its code.
    pub fn exit_code(&mut self, within: Duration) -> Option<i32> {
        let t0 = Instant::now();
        while t0.elapsed() < within {
            if let Ok(Some(s)) = self.child.try_wait() {
                return s.code();
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        None
    }
}

impl Drop for Flight {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}
