//! What one iceoryx2 operation costs on this machine, in one process (`cargo bench -p s2es-iox --bench iox_ops`):
//! the numbers that decide how a round should use the library (how many sends, how many polls).

use iceoryx2::prelude::*;
use s2es_common::WorldMsg;
use s2es_common::messages::Phase;
use std::hint::black_box;
use std::time::Instant;

fn ns_per(iters: u32, mut f: impl FnMut()) -> f64 {
    for _ in 0..iters / 10 {
        f();
    }
    let t = Instant::now();
    for _ in 0..iters {
        f();
    }
    t.elapsed().as_nanos() as f64 / iters as f64
}

/// Mean ns of the part of each iteration that `f` times itself (it returns that part's duration).
fn split_ns(iters: u32, mut f: impl FnMut() -> std::time::Duration) -> f64 {
    for _ in 0..iters / 10 {
        f();
    }
    let total: std::time::Duration = (0..iters).map(|_| f()).sum();
    total.as_nanos() as f64 / iters as f64
}

// Long on purpose: one measurement after another, each printed as it is made.
fn main() {
    let prefix = format!("s2bench{}_", std::process::id());
    let mut cfg = iceoryx2::config::Config::default();
    cfg.global.prefix = FileName::new(prefix.as_bytes()).unwrap();
    let node = NodeBuilder::new().config(&cfg).create::<ipc::Service>().unwrap();
    let one = node
        .service_builder(&"bench/one".try_into().unwrap())
        .publish_subscribe::<WorldMsg>()
        .enable_safe_overflow(false)
        .subscriber_max_buffer_size(2)
        .open_or_create()
        .unwrap();
    let publ = one.publisher_builder().create().unwrap();
    let sub = one.subscriber_builder().buffer_size(2).create().unwrap();
    let msg = WorldMsg::new(Phase::Outcome, 0, 0);
    let send_recv = ns_per(200_000, || {
        publ.send_copy(msg).unwrap();
        black_box(sub.receive().unwrap());
    });
    let empty = ns_per(1_000_000, || {
        black_box(sub.receive().unwrap().is_some());
    });
    let has = ns_per(1_000_000, || {
        black_box(sub.has_samples().unwrap());
    });
    let n = 30;
    let slice = node
        .service_builder(&"bench/slice".try_into().unwrap())
        .publish_subscribe::<[WorldMsg]>()
        .enable_safe_overflow(false)
        .subscriber_max_buffer_size(2)
        .open_or_create()
        .unwrap();
    let spub = slice.publisher_builder().initial_max_slice_len(n).create().unwrap();
    let ssub = slice.subscriber_builder().buffer_size(2).create().unwrap();
    let msgs = vec![msg; n];
    let slice_send_recv = ns_per(200_000, || {
        spub.loan_slice_uninit(n).unwrap().write_from_slice(&msgs).send().unwrap();
        black_box(ssub.receive().unwrap());
    });
    // A knowledge drain at N = 30: every peer published one message this phase. On one N × N service
    // (the bus's first layout) each receive scans all N connections; on one 1 → N service per sender
    // (the layout since) a drain polls each sender's subscriber once.
    let many = node
        .service_builder(&"bench/many".try_into().unwrap())
        .publish_subscribe::<WorldMsg>()
        .enable_safe_overflow(false)
        .max_publishers(n)
        .subscriber_max_buffer_size(2)
        .open_or_create()
        .unwrap();
    let pubs: Vec<_> = (0..n).map(|_| many.publisher_builder().create().unwrap()).collect();
    let msub = many.subscriber_builder().buffer_size(2).create().unwrap();
    let shared_drain = split_ns(20_000, || {
        for p in &pubs {
            p.send_copy(msg).unwrap();
        }
        let t = Instant::now();
        while let Some(s) = msub.receive().unwrap() {
            black_box(s.payload());
        }
        t.elapsed()
    });
    // Late in learning the triggers rarely fire: what a drain costs when no peer sent anything.
    let shared_empty = ns_per(200_000, || {
        black_box(msub.receive().unwrap().is_some());
    });
    let singles: Vec<_> = (0..n)
        .map(|i| {
            let s = node
                .service_builder(&format!("bench/single{i}").as_str().try_into().unwrap())
                .publish_subscribe::<WorldMsg>()
                .enable_safe_overflow(false)
                .subscriber_max_buffer_size(2)
                .open_or_create()
                .unwrap();
            let p = s.publisher_builder().create().unwrap();
            let r = s.subscriber_builder().buffer_size(2).create().unwrap();
            (s, p, r)
        })
        .collect();
    let per_sender_drain = split_ns(20_000, || {
        for (_, p, _) in &singles {
            p.send_copy(msg).unwrap();
        }
        let t = Instant::now();
        for (_, _, r) in &singles {
            if let Some(s) = r.receive().unwrap() {
                black_box(s.payload());
            }
        }
        t.elapsed()
    });
    // Coordination slots: one blackboard entry per agent, a write by the world, a poll and a read by
    // the agent (what a round costs per agent in place of a sample's loan, send, receive and release).
    let board = node
        .service_builder(&"bench/board".try_into().unwrap())
        .blackboard_creator::<u64>()
        .add::<WorldMsg>(0, msg)
        .create()
        .unwrap();
    let writer = board.writer_builder().create().unwrap();
    let reader = board.reader_builder().create().unwrap();
    let slot_w = writer.entry::<WorldMsg>(&0).unwrap();
    let slot_r = reader.entry::<WorldMsg>(&0).unwrap();
    let mut last = slot_r.get();
    let board_write_read = ns_per(1_000_000, || {
        slot_w.update_with_copy(msg);
        if !slot_r.is_up_to_date(&last) {
            last = slot_r.get();
        }
        black_box(&last);
    });
    let board_poll = ns_per(1_000_000, || {
        black_box(slot_r.is_up_to_date(&last));
    });
    println!("iceoryx2 0.10, one process, ns per operation:");
    println!("| operation | ns |\n|---|---|");
    println!("| send_copy + receive of one WorldMsg (1 → 1) | {send_recv:.0} |");
    println!("| receive on an empty subscriber | {empty:.0} |");
    println!("| has_samples on an empty subscriber | {has:.0} |");
    println!("| loan + write + send + receive of {n} WorldMsg as one slice | {slice_send_recv:.0} |");
    println!("| blackboard slot: write + poll + read of one WorldMsg | {board_write_read:.0} |");
    println!("| blackboard slot: poll with nothing new | {board_poll:.0} |");
    println!("| drain (after {n} sends) of one subscriber with {n} publishers | {shared_drain:.0} |");
    println!("| drain (after {n} sends) of {n} one-publisher subscribers | {per_sender_drain:.0} |");
    let per_sender_empty = ns_per(200_000, || {
        for (_, _, r) in &singles {
            black_box(r.receive().unwrap().is_some());
        }
    });
    println!("| empty drain of one subscriber with {n} publishers | {shared_empty:.0} |");
    println!("| empty drain of {n} one-publisher subscribers | {per_sender_empty:.0} |");
    drop((pubs, msub, many, singles));
    // iceoryx2 keeps one node counter per prefix in /dev/shm by design: leave nothing behind.
    drop((slot_w, slot_r, writer, reader, board));
    drop((spub, ssub, slice, publ, sub, one, node));
    for e in std::fs::read_dir("/dev/shm").into_iter().flatten().flatten() {
        if e.file_name().as_encoded_bytes().starts_with(prefix.as_bytes()) {
            let _ = std::fs::remove_file(e.path());
        }
    }
}
