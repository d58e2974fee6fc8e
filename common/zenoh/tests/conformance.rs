//! The transport contract's conformance suite over Zenoh: world and tanks as threads of this test,
//! each with its own session and link over loopback, as separate processes would have; TLS with a
//! run's own certificates and the router's access control, as a run has them.

use s2es_common::checks::Limits;
use s2es_common::kinds::KnowledgeServices;
use s2es_common::messages::PROTOCOL_VERSION;
use s2es_transport::conformance::{Harness, Tank, play_over};
use s2es_transport::{Bounds, TransportError, WorldLink};
use s2es_zenoh::{ZenohAgent, ZenohConfig, ZenohWorld};
use std::sync::atomic::AtomicBool;

/// The setting, and the folder that stands for the run's folder (its credentials), removed on drop.
struct Zenoh(ZenohConfig, std::path::PathBuf);

impl Drop for Zenoh {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.1);
    }
}

impl Harness for Zenoh {
    const NAME: &'static str = "Zenoh";
    const SEPARATE: bool = true;

    fn new(agents: usize, bounds: Bounds) -> Zenoh {
        let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
        let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_nanos();
        let run = std::env::temp_dir().join(format!("s2es-conformance-{}-{nanos}", std::process::id()));
        std::fs::create_dir_all(&run).unwrap();
        s2es_zenoh::tls::issue(&run, agents, &["127.0.0.1".into()]).unwrap();
        let cfg = ZenohConfig {
            prefix: format!("s2es/conformance_{}_{nanos}", std::process::id()),
            agents,
            listen: format!("tcp/127.0.0.1:{port}"),
            connect: format!("tcp/127.0.0.1:{port}"),
            timeout: bounds.timeout,
            stall: bounds.stall,
            limits: Limits::for_agents(agents),
            version: PROTOCOL_VERSION,
            config: 0,
            tls: Some(run.join(s2es_common::files::TLS_DIR)),
            // As a run of the spec's episode lengths.
            lowlatency: true,
        };
        Zenoh(cfg, run)
    }

    fn world(&self, _: Vec<Tank>) -> Result<Box<dyn WorldLink + '_>, TransportError> {
        Ok(Box::new(ZenohWorld::create(&self.0)?))
    }

    fn play(&self, id: usize, tank: Tank, release: &AtomicBool) -> Result<(), TransportError> {
        let mut end = ZenohAgent::create(&self.0, id, KnowledgeServices::experience())?;
        let (link, bus) = end.split();
        play_over(id, self.0.agents, tank, link, bus, release)
    }
}

s2es_transport::conformance_tests!(Zenoh);
