//! The transport contract's conformance suite over iceoryx2: world and tanks as threads of this test,
//! each with its own node, in a namespace of its own per case.

use s2es_iox::{IoxAgent, IoxConfig, IoxWorld, cleanup_namespace};
use s2es_transport::conformance::{Harness, Tank, play_over};
use s2es_transport::{Bounds, TransportError, WorldLink};
use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};

struct Iox(IoxConfig);

impl Harness for Iox {
    const NAME: &'static str = "iceoryx2";
    const SEPARATE: bool = true;

    fn new(agents: usize, bounds: Bounds) -> Iox {
        static CASE: AtomicU32 = AtomicU32::new(0);
        let ns = format!("s2es_cf{}_{}_", CASE.fetch_add(1, Ordering::Relaxed), std::process::id());
        Iox(IoxConfig { timeout: bounds.timeout, stall: bounds.stall, ..IoxConfig::new(ns, agents) })
    }

    fn world(&self, _: Vec<Tank>) -> Result<Box<dyn WorldLink + '_>, TransportError> {
        Ok(Box::new(IoxWorld::create(&self.0)?))
    }

    fn play(&self, id: usize, tank: Tank, release: &AtomicBool) -> Result<(), TransportError> {
        let mut end = IoxAgent::create(&self.0, id)?;
        let (link, bus) = end.split();
        play_over(id, self.0.agents, tank, link, bus, release)
    }
}

impl Drop for Iox {
    fn drop(&mut self) {
        cleanup_namespace(&self.0.namespace);
    }
}

s2es_transport::conformance_tests!(Iox);
