//! Who may join a Zenoh run (issue 21). When a run folder is prepared, [`issue`] makes a certificate
//! authority of the run's own and, signed by it, one certificate per process (common name `world`
//! or `agent_<i>`) into the folder's `tls/`, owner-only; the authority's private key is dropped once
//! they are signed, so no one can make another. Every link is then TLS with mutual authentication
//! against that authority ([`Credentials`]): a process without the run's certificates, or with
//! another run's, does not get through the handshake. The world's router lets each tank publish,
//! subscribe and declare its token only on its own keys ([`access_control`], Zenoh's access
//! control keyed by the certificate's common name), so a tank holding another's certificate cannot
//! speak as that other.

use std::io::Read;
use std::os::unix::fs::{MetadataExt, PermissionsExt};
use std::path::{Path, PathBuf};

use base64::Engine;
use rcgen::{
    BasicConstraints, CertificateParams, DistinguishedName, DnType, ExtendedKeyUsagePurpose, IsCa, Issuer, KeyPair,
    KeyUsagePurpose,
};
use serde_json::json;

use s2es_common::bounded;
use s2es_common::files;
use s2es_common::messages::KnowledgeKind;
use s2es_common::names::{WORLD, agent_name};
use s2es_transport::TransportError;

/// Largest certificate or key file: well under a KiB in practice.
const MAX_PEM_BYTES: u64 = 64 << 10;

/// Make the run's authority and every process's certificate and key in `run_dir/tls/` (mode 0700,
/// keys 0600). `world_names`: the host names and addresses tanks reach the world at; a tank checks
/// the world's certificate against the one it connects to.
pub fn issue(run_dir: &Path, agents: usize, world_names: &[String]) -> Result<(), String> {
    let dir = run_dir.join(files::TLS_DIR);
    private_dir(&dir)?;
    fn made(what: &str) -> impl Fn(rcgen::Error) -> String + '_ {
        move |e| format!("cannot make the run's {what}: {e}")
    }
    let ca_key = KeyPair::generate().map_err(made("certificate authority"))?;
    let mut ca = CertificateParams::default();
    ca.distinguished_name = named("s2es run authority");
    ca.is_ca = IsCa::Ca(BasicConstraints::Constrained(0));
    ca.key_usages = vec![KeyUsagePurpose::KeyCertSign, KeyUsagePurpose::DigitalSignature];
    let ca_cert = ca.self_signed(&ca_key).map_err(made("certificate authority"))?;
    write(&run_dir.join(files::TLS_CA), ca_cert.pem(), false)?;
    // The authority's key lives only in this issuer and goes with it.
    let issuer = Issuer::new(ca, ca_key);
    let roles = std::iter::once((WORLD.to_string(), world_names.to_vec()))
        .chain((0..agents).map(|i| (agent_name(i), Vec::new())));
    for (role, names) in roles {
        let key = KeyPair::generate().map_err(made(&role))?;
        let mut p = CertificateParams::new(names).map_err(made(&role))?;
        p.distinguished_name = named(&role);
        p.key_usages = vec![KeyUsagePurpose::DigitalSignature];
        p.extended_key_usages = if role == WORLD {
            vec![ExtendedKeyUsagePurpose::ServerAuth, ExtendedKeyUsagePurpose::ClientAuth]
        } else {
            vec![ExtendedKeyUsagePurpose::ClientAuth]
        };
        let cert = p.signed_by(&key, &issuer).map_err(made(&role))?;
        write(&run_dir.join(files::tls_cert(&role)), cert.pem(), false)?;
        write(&run_dir.join(files::tls_key(&role)), key.serialize_pem(), true)?;
    }
    Ok(())
}

fn named(common_name: &str) -> DistinguishedName {
    let mut dn = DistinguishedName::new();
    dn.push(DnType::CommonName, common_name);
    dn
}

/// `tls/`, owner-only: one already there must be a private folder of this user's, not a link.
fn private_dir(dir: &Path) -> Result<(), String> {
    let bad = |why: String| format!("cannot keep the run's credentials in {}: {why}", dir.display());
    bounded::private_dir(dir).map_err(bad)?;
    std::fs::set_permissions(dir, std::fs::Permissions::from_mode(0o700)).map_err(|e| bad(e.to_string()))
}

fn write(path: &Path, text: String, secret: bool) -> Result<(), String> {
    let done = if secret { bounded::write_private(path, text) } else { bounded::write_file(path, text) };
    done.map_err(|e| format!("cannot write {}: {e}", path.display()))
}

/// What one process presents and trusts: the run's authority, its certificate and its key, as Zenoh
/// takes them (base64 of the PEM text), read here without following links and within bounds.
pub(crate) struct Credentials {
    pub(crate) ca: String,
    pub(crate) cert: String,
    pub(crate) key: String,
}

impl Credentials {
    /// `role`'s credentials from the run's `tls/` folder `dir`. A key that other users can read is
    /// refused, as ssh refuses one.
    pub(crate) fn load(dir: &Path, role: &str) -> Result<Credentials, TransportError> {
        let file = |name: String| -> PathBuf { dir.join(Path::new(&name).file_name().expect("a file name")) };
        let read = |path: PathBuf, label: &str, secret: bool| -> Result<String, TransportError> {
            let unusable = |why: String| {
                TransportError::Unusable(format!(
                    "cannot use this run's credentials: {}: {why} (each host needs tls/ca.pem, and {role} its own \
                     tls/{role}.pem and tls/{role}.key, as s2es run --prepare-only made them)",
                    path.display()
                ))
            };
            let f = bounded::open_regular(&path).map_err(|e| unusable(e.to_string()))?;
            let mode = f.metadata().map_err(|e| unusable(e.to_string()))?.mode();
            if secret && mode & 0o077 != 0 {
                return Err(unusable(format!("other users can read it (mode {:o}); chmod 600 it", mode & 0o777)));
            }
            let mut bytes = Vec::new();
            f.take(MAX_PEM_BYTES + 1).read_to_end(&mut bytes).map_err(|e| unusable(e.to_string()))?;
            if bytes.len() as u64 > MAX_PEM_BYTES {
                return Err(unusable(bounded::too_large(MAX_PEM_BYTES, "certificate or key").to_string()));
            }
            pem_block(&bytes, label).map_err(unusable)?;
            Ok(base64::engine::general_purpose::STANDARD.encode(bytes))
        };
        Ok(Credentials {
            ca: read(file(files::TLS_CA.into()), "CERTIFICATE", false)?,
            cert: read(file(files::tls_cert(role)), "CERTIFICATE", false)?,
            key: read(file(files::tls_key(role)), "PRIVATE KEY", true)?,
        })
    }
}

/// Whether `bytes` open with a PEM block of `label` whose body is base64: a damaged or foreign
/// file is named here, in one line, instead of failing inside Zenoh's TLS set-up as a world that
/// cannot be reached.
fn pem_block(bytes: &[u8], label: &str) -> Result<(), String> {
    let text = std::str::from_utf8(bytes).map_err(|_| format!("not a PEM {label} (not text)"))?;
    let (begin, end) = (format!("-----BEGIN {label}-----"), format!("-----END {label}-----"));
    let mut lines = text.lines().map(str::trim).filter(|l| !l.is_empty());
    if lines.next() != Some(begin.as_str()) {
        return Err(format!("not a PEM {label} (its first line is not {begin})"));
    }
    let body: String = lines.by_ref().take_while(|l| *l != end).collect();
    let whole = text.contains(&end);
    match base64::engine::general_purpose::STANDARD.decode(&body) {
        Ok(der) if whole && !der.is_empty() => Ok(()),
        _ if !whole => Err(format!("not a PEM {label} (no {end} line)")),
        _ => Err(format!("a damaged PEM {label} (its body is not base64)")),
    }
}

/// The world router's access control: nothing is allowed but, for each tank (by its certificate's
/// common name), what its ports need — put its replies and its own knowledge, subscribe to its
/// coordination, the knowledge broadcasts and the answers to it, declare its own token and watch
/// everyone's; and back to it, its coordination, the others' knowledge and answers, and the tokens
/// and subscriptions of the run. The world's own session is local to the router and not filtered.
/// `prefix`: the run's key prefix; `agents`: its tanks.
pub(crate) fn access_control(prefix: &str, agents: usize) -> String {
    let k = |rest: String| format!("{prefix}/{rest}");
    let answers = KnowledgeKind::Answer.spec().service;
    let (mut rules, mut subjects, mut policies) = (Vec::new(), Vec::new(), Vec::new());
    for i in 0..agents {
        let me = agent_name(i);
        let rule = |what: &str, messages: &[&str], flow: &str, keys: Vec<String>| {
            json!({ "id": format!("{me}_{what}"), "messages": messages, "flows": [flow],
                    "permission": "allow", "key_exprs": keys })
        };
        let own = [
            rule(
                "sends",
                &["put"],
                "ingress",
                vec![k(format!("replies/{me}")), k(format!("knowledge/*/{me}")), k(format!("{answers}/*/{me}"))],
            ),
            rule(
                "listens",
                &["declare_subscriber"],
                "ingress",
                vec![k(format!("coord/{me}")), k("knowledge/*/*".into()), k(format!("{answers}/{me}/*"))],
            ),
            rule("token", &["liveliness_token"], "ingress", vec![k(format!("alive/{me}/**"))]),
            rule(
                "watches",
                &["declare_liveliness_subscriber", "liveliness_query"],
                "ingress",
                vec![k("alive/**".into())],
            ),
            rule(
                "receives",
                &["put"],
                "egress",
                vec![k(format!("coord/{me}")), k("knowledge/*/*".into()), k(format!("{answers}/{me}/*"))],
            ),
            rule("sees", &["declare_subscriber", "liveliness_token", "reply"], "egress", vec![k("**".into())]),
        ];
        policies.push(json!({ "rules": own.iter().map(|r| r["id"].clone()).collect::<Vec<_>>(), "subjects": [&me] }));
        rules.extend(own);
        subjects.push(json!({ "id": me, "cert_common_names": [me] }));
    }
    json!({ "enabled": true, "default_permission": "deny", "rules": rules, "subjects": subjects, "policies": policies })
        .to_string()
}
