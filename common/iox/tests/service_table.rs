//! docs/architecture.md's table of iceoryx2 services against the services a world and its tanks
//! really open, every knowledge kind included: a service renamed, added or dropped in the code and
//! not in the doc (or the other way round) fails here.

use s2es_common::kinds::KnowledgeServices;
use s2es_common::messages::KnowledgeKind;
use s2es_iox::{IoxAgent, IoxConfig, IoxWorld, cleanup_namespace, services};
use std::collections::BTreeSet;
use std::sync::Barrier;

/// `agent_3`, `agent_<i>` and `agent_<j>` all as `agent_<n>`.
fn generic(name: &str) -> String {
    let mut out = String::new();
    let mut rest = name;
    while let Some(at) = rest.find("agent_") {
        out.push_str(&rest[..at]);
        out.push_str("agent_<n>");
        rest = &rest[at + "agent_".len()..];
        let end = if rest.starts_with('<') {
            rest.find('>').map_or(rest.len(), |e| e + 1)
        } else {
            rest.find(|c: char| !c.is_ascii_digit()).unwrap_or(rest.len())
        };
        rest = &rest[end..];
    }
    out.push_str(rest);
    out
}

/// The services of the doc's table (each row under `| service | payload |`), each with its pattern: a
/// name's `(blackboard)` or `(event)`, publish-subscribe when it says neither.
fn documented() -> BTreeSet<(String, String)> {
    let doc = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/architecture.md")).unwrap();
    let table = doc.split("| service | payload | senders → receivers |").nth(1).expect("the service table");
    let rows = table.lines().skip(2).take_while(|l| l.starts_with('|'));
    let mut services = BTreeSet::new();
    for row in rows {
        let first = row.split('|').nth(1).unwrap_or_default();
        // `name` (pattern), `name`, …: the odd pieces are names, each followed by its remark.
        let pieces: Vec<&str> = first.split('`').collect();
        for pair in pieces[1..].chunks(2) {
            let remark = pair.get(1).copied().unwrap_or_default();
            let pattern = ["blackboard", "event"].into_iter().find(|p| remark.contains(&format!("({p})")));
            services.insert((generic(pair[0]), pattern.unwrap_or("publish-subscribe").to_string()));
        }
    }
    services
}

/// An end (or why it did not open), held until the listing is taken.
fn hold<T, E>(end: Result<T, E>, opened: &Barrier, listed: &Barrier) -> Result<(), E> {
    opened.wait();
    listed.wait();
    end.map(drop)
}

#[test]
fn the_architecture_docs_service_table_is_what_a_run_opens() {
    let ns = format!("s2es_st{}_", std::process::id());
    let all = [
        KnowledgeKind::Augmented,
        KnowledgeKind::Regular,
        KnowledgeKind::Inquiry,
        KnowledgeKind::Answer,
        KnowledgeKind::Episode,
    ];
    let cfg = IoxConfig { services: KnowledgeServices::of(&all, 30), ..IoxConfig::new(ns.clone(), 3) };
    // The world and the tanks each open their end in a thread, as processes would (each waits for the
    // others); the listing is taken while every end is open, whether or not all opened.
    let (opened, listed) = (Barrier::new(5), Barrier::new(5));
    let listing = std::thread::scope(|s| {
        let (cfg, opened, listed) = (&cfg, &opened, &listed);
        let world = s.spawn(move || hold(IoxWorld::create(cfg), opened, listed));
        let tanks: Vec<_> = (0..3).map(|i| s.spawn(move || hold(IoxAgent::create(cfg, i), opened, listed))).collect();
        opened.wait();
        let listing = services(cfg);
        listed.wait();
        let ends: Vec<Result<(), _>> =
            std::iter::once(world).chain(tanks).map(|t| t.join().expect("no panic")).collect();
        ends.into_iter().collect::<Result<(), _>>().and(listing)
    });
    cleanup_namespace(&ns);
    let opened = listing.expect("a world and three tanks open their services");
    let code: BTreeSet<(String, String)> = opened.iter().map(|(name, p)| (generic(name), p.clone())).collect();
    assert!(code.len() >= 7, "{opened:?}");
    let doc = documented();
    let undocumented: Vec<_> = code.difference(&doc).collect();
    let unopened: Vec<_> = doc.difference(&code).collect();
    assert!(
        undocumented.is_empty(),
        "docs/architecture.md's service table lacks {undocumented:?} (opened: {opened:?})"
    );
    assert!(unopened.is_empty(), "docs/architecture.md's service table names {unopened:?}, which no run opens");
}
