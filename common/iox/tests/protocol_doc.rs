//! docs/protocol.md's payload sections against the Rust types: a foreign tank is written from the
//! doc, so a layout, an offset or an iceoryx2 type name that drifts from the code fails here.
//!
//! A section is a heading `` ### `Type` ``, a line `` Type name: `…` · size N · align A `` and a table
//! `| field | type | offset | size |` of the named fields (`_pad`/`_tail` included, implicit padding not).

use std::collections::BTreeMap;
use std::mem::{align_of, offset_of, size_of};

use iceoryx2::prelude::ZeroCopySend;
use s2es_common::messages::{
    AgentMsg, Answer, AugmentedExperience, Inquiry, KINDS, KnowledgeKind, PROTOCOL_VERSION, RegularExperience, Senders,
    WorldMsg,
};
use s2es_iox::{Slotted, Stamped};

#[derive(Debug, PartialEq)]
struct Field {
    name: String,
    ty: String,
    offset: usize,
    size: usize,
}

#[derive(Debug, PartialEq)]
struct Layout {
    type_name: String,
    size: usize,
    align: usize,
    fields: Vec<Field>,
}

/// A field's type as the doc writes it (module paths dropped: `WorldMsg`, `[f32; 18]`) and its size.
fn field<T, F>(_: impl Fn(&T) -> &F) -> (String, usize) {
    let name = std::any::type_name::<F>();
    (name.rsplit("::").next().unwrap_or(name).to_string(), size_of::<F>())
}

/// The layout of a type as iceoryx2 sees it, every field named in order.
macro_rules! layout {
    ($t:ty: $($f:ident),+ $(,)?) => {{
        type T = $t;
        // A pattern without `..`: a field added to the type and not here does not compile.
        let _every_field = |v: T| {
            let T { $($f: _),+ } = v;
        };
        Layout {
            // SAFETY: reads the type's name; nothing is placed in shared memory.
            type_name: unsafe { <T as ZeroCopySend>::type_name() }.to_string(),
            size: size_of::<T>(),
            align: align_of::<T>(),
            fields: vec![$({
                let (ty, size) = field(|v: &T| &v.$f);
                Field { name: stringify!($f).to_string(), ty, offset: offset_of!(T, $f), size }
            }),+],
        }
    }};
}

/// Every type that crosses a process boundary, by its section heading.
fn code() -> BTreeMap<String, Layout> {
    let world = layout!(WorldMsg: episode, step, knowledge, reward, senders, phase, end, terminated, truncated,
        active, valid, episode_over, starts_next, obs, first_active, first_valid, _pad, first_obs, _tail);
    let reply =
        layout!(AgentMsg: agent, episode, step, version, communications, packets, answered, phase, action, _pad);
    let mut all = BTreeMap::from([
        ("WorldMsg".to_string(), world),
        ("AgentMsg".to_string(), reply),
        ("Senders".to_string(), layout!(Senders: words)),
        ("Stamped<WorldMsg>".to_string(), layout!(Stamped<WorldMsg>: seq, msg)),
        ("Stamped<AgentMsg>".to_string(), layout!(Stamped<AgentMsg>: seq, msg)),
    ]);
    // Every knowledge kind's payload (an episode is a slice of regular experiences), and its slot
    // value but an episode's: a kind added without its type here does not compile.
    for spec in KINDS {
        let (heading, layout) = match spec.kind {
            KnowledgeKind::Augmented => (
                "AugmentedExperience",
                layout!(AugmentedExperience: sender, episode, step, y, q, action, has_q, _pad, obs),
            ),
            KnowledgeKind::Regular | KnowledgeKind::Episode => (
                "RegularExperience",
                layout!(RegularExperience: sender, episode, step, reward, action, next_valid, terminal, _pad, obs,
                    next_obs),
            ),
            KnowledgeKind::Inquiry => ("Inquiry", layout!(Inquiry: sender, episode, step, valid, _pad, obs)),
            KnowledgeKind::Answer => ("Answer", layout!(Answer: sender, asker, episode, step, q, action, _pad)),
        };
        assert_eq!(spec.packet_bytes, layout.size, "{heading}: the traffic logs count its size");
        all.insert(heading.to_string(), layout);
        let slot = match spec.kind {
            KnowledgeKind::Augmented => layout!(Stamped<AugmentedExperience>: seq, msg),
            KnowledgeKind::Regular => layout!(Stamped<RegularExperience>: seq, msg),
            KnowledgeKind::Inquiry => layout!(Stamped<Inquiry>: seq, msg),
            KnowledgeKind::Answer => layout!(Stamped<Answer>: seq, msg),
            KnowledgeKind::Episode => continue,
        };
        all.insert(format!("Stamped<{heading}>"), slot);
    }
    all
}

fn doc() -> String {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/protocol.md");
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{path}: {e}"))
}

/// The doc without its fenced blocks, whose backticks do not quote.
fn prose(doc: &str) -> String {
    let mut fenced = false;
    let keep = |l: &&str| {
        fenced ^= l.trim_start().starts_with("```");
        !fenced && !l.trim_start().starts_with("```")
    };
    doc.lines().filter(keep).collect::<Vec<_>>().join("\n")
}

/// Every `` ### `Type` `` section of the doc, by heading.
fn sections(doc: &str) -> BTreeMap<String, Layout> {
    let mut out = BTreeMap::new();
    let mut lines = doc.lines().map(str::trim).peekable();
    while let Some(line) = lines.next() {
        let Some(heading) = line.strip_prefix("### `").and_then(|h| h.strip_suffix('`')) else { continue };
        let mut next = || lines.find(|l| !l.is_empty()).unwrap_or_else(|| panic!("{heading}: the section ends early"));
        let head = next();
        let parts: Vec<&str> = head.split(" · ").collect();
        let [name, size, align] = parts[..] else {
            panic!("{heading}: not `Type name: … · size N · align A`: {head}")
        };
        let number = |s: &str, key: &str| -> usize {
            s.strip_prefix(key).and_then(|n| n.parse().ok()).unwrap_or_else(|| panic!("{heading}: {s:?}"))
        };
        let type_name = name.strip_prefix("Type name: `").and_then(|n| n.strip_suffix('`'));
        let type_name = type_name.unwrap_or_else(|| panic!("{heading}: {name:?}")).to_string();
        let (size, align) = (number(size, "size "), number(align, "align "));
        let header = next();
        assert_eq!(header, "| field | type | offset | size |", "{heading}");
        assert!(next().starts_with("|---"), "{heading}: the table's second line");
        let mut fields = Vec::new();
        while let Some(row) = lines.next_if(|l| l.starts_with('|')) {
            let cells: Vec<&str> = row.trim_matches('|').split('|').map(str::trim).collect();
            let [name, ty, offset, size] = cells[..] else { panic!("{heading}: row {row}") };
            let cell = |s: &str| s.parse().unwrap_or_else(|_| panic!("{heading}: row {row}: {s:?}"));
            fields.push(Field { name: name.into(), ty: ty.into(), offset: cell(offset), size: cell(size) });
        }
        let old = out.insert(heading.to_string(), Layout { type_name, size, align, fields });
        assert!(old.is_none(), "two sections of {heading}");
    }
    out
}

#[test]
fn the_doc_has_every_payload_as_the_code_lays_it_out() {
    let (code, doc) = (code(), sections(&doc()));
    let (theirs, ours): (Vec<_>, Vec<_>) = (doc.keys().collect(), code.keys().collect());
    assert_eq!(theirs, ours, "the doc's payload sections and the types that cross a process boundary");
    let wrong: Vec<String> = code.iter().flat_map(|(heading, layout)| drift(heading, &doc[heading], layout)).collect();
    assert!(wrong.is_empty(), "docs/protocol.md against the Rust types:\n{}", wrong.join("\n"));
}

/// Where a section says other than the type: one line each.
fn drift(heading: &str, doc: &Layout, code: &Layout) -> Vec<String> {
    let head = |l: &Layout| format!("type name {} · size {} · align {}", l.type_name, l.size, l.align);
    let mut out = Vec::new();
    if head(doc) != head(code) {
        out.push(format!("{heading}: the doc says {}, the code {}", head(doc), head(code)));
    }
    let row = |f: Option<&Field>| {
        f.map_or("nothing".into(), |f| format!("| {} | {} | {} | {} |", f.name, f.ty, f.offset, f.size))
    };
    for i in 0..doc.fields.len().max(code.fields.len()) {
        let (d, c) = (doc.fields.get(i), code.fields.get(i));
        if d != c {
            out.push(format!("{heading}, row {}: the doc says {}, the code {}", i + 1, row(d), row(c)));
        }
    }
    out
}

#[test]
fn type_names_are_the_protocols_own() {
    let code = code();
    for (heading, layout) in &code {
        assert!(layout.type_name.starts_with("s2es::"), "{heading}: {}", layout.type_name);
    }
    // A slot's value is named after its message.
    fn stamped<T: Slotted>() -> (&'static str, String) {
        // SAFETY: reads the types' names only.
        unsafe {
            (<Stamped<T> as ZeroCopySend>::type_name(), format!("s2es::Stamped<{}>", <T as ZeroCopySend>::type_name()))
        }
    }
    let slots = [
        stamped::<WorldMsg>(),
        stamped::<AgentMsg>(),
        stamped::<AugmentedExperience>(),
        stamped::<RegularExperience>(),
        stamped::<Inquiry>(),
        stamped::<Answer>(),
    ];
    for (name, rule) in slots {
        assert_eq!(name, rule);
    }
    // The blackboard key and the pub-sub user header keep Rust's names of primitives, which iceoryx2's
    // other language bindings write the same way.
    // SAFETY: reads the types' names only.
    unsafe {
        assert_eq!(<u64 as ZeroCopySend>::type_name(), "u64");
        assert_eq!(<() as ZeroCopySend>::type_name(), "()");
    }
    // Every name the doc gives anywhere (the service tables too) is one of them, none a module path.
    let known: Vec<&str> = code.values().map(|l| l.type_name.as_str()).collect();
    let prose = prose(&doc());
    let quoted: Vec<&str> = prose.split('`').skip(1).step_by(2).collect();
    let unknown: Vec<_> = quoted.iter().filter(|q| q.starts_with("s2es::") && !known.contains(q)).collect();
    assert!(unknown.is_empty(), "docs/protocol.md names types no payload has: {unknown:?}");
    let paths: Vec<_> = quoted.iter().filter(|q| q.starts_with("s2es_") && q.contains("::")).collect();
    assert!(paths.is_empty(), "docs/protocol.md gives Rust module paths as type names: {paths:?}");
}

#[test]
fn the_doc_speaks_the_codes_protocol_version() {
    let doc = doc();
    let title = doc.lines().next().unwrap_or_default();
    assert_eq!(title, format!("# The tank protocol (protocol version {PROTOCOL_VERSION})"));
}
