//! The version-independent instance: the call sequence, typed access that
//! changes nothing when refused, resource URIs.

use guidance_executive::abi::path_of_uri;
use guidance_executive::instance::{Instance, Mode, Value};
use guidance_executive::variables::{guid, vr, Ty, VARIABLES};
use sim_host::campaign::Campaign;
use sim_host::scenario::Scenario;
use sim_host::uplink::Law;

fn resources() -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("fmu-resources-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let plan = Campaign::new(Scenario { samples: 1, ..Scenario::reference() }).unwrap().plan(Law::Tg).unwrap().clone();
    let mut buf = vec![0u8; 1 << 17];
    std::fs::write(dir.join("plan.gcpl"), plan.encode(&mut buf).unwrap()).unwrap();
    dir
}

#[test]
fn value_references_are_table_indices_and_names_are_unique() {
    for (k, v) in VARIABLES.iter().enumerate() {
        assert_eq!(vr(v.name) as usize, k);
        assert_eq!(VARIABLES.iter().filter(|w| w.name == v.name).count(), 1, "{}", v.name);
    }
    assert_eq!(guid(), guid());
    assert_eq!(guid().len(), 38);
}

#[test]
fn refused_calls_change_nothing() {
    let dir = resources();
    let mut me = Instance::new("t", &dir, std::rc::Rc::new(|_, _, _| {})).unwrap();
    // Reading before initialisation, stepping before it: sequence errors.
    assert!(me.get(&[vr("status")], Ty::Integer).is_err());
    assert!(me.do_step(me.time(), 60.0).is_err());
    me.enter_initialization().unwrap();
    // A wrong type, an output, an unknown reference: refused, and the
    // valid entries of the same call are not applied either.
    let fix = vr("fix.dx");
    assert!(me.set(&[fix, vr("fix.valid")], vec![Value::Real(5.0), Value::Real(1.0)]).is_err());
    assert!(me.set(&[fix, vr("status")], vec![Value::Real(5.0), Value::Integer(3)]).is_err());
    assert!(me.set(&[fix, 999], vec![Value::Real(5.0), Value::Real(1.0)]).is_err());
    assert_eq!(me.get(&[fix], Ty::Real).unwrap(), vec![Value::Real(0.0)]);
    me.set(&[vr("law")], vec![Value::Integer(7)]).unwrap();
    assert!(me.exit_initialization().unwrap_err().to_string().contains("law = 7"));
    assert_eq!(me.mode(), Mode::Initialization);
    me.set(&[vr("law")], vec![Value::Integer(2)]).unwrap();
    me.exit_initialization().unwrap();
    // Parameters are fixed now; inputs may still be set.
    assert!(me.set(&[vr("gate_nis")], vec![Value::Real(9.0)]).is_err());
    me.set(&[fix], vec![Value::Real(1.0)]).unwrap();
    // A communication point that is not the FMU's time.
    assert!(me.do_step(me.time() + 1.0, 60.0).is_err());
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn resource_uris_decode_to_paths() {
    assert_eq!(path_of_uri("file:///tmp/a%20b/resources").unwrap(), std::path::PathBuf::from("/tmp/a b/resources"));
    assert_eq!(path_of_uri("file:/tmp/x").unwrap(), std::path::PathBuf::from("/tmp/x"));
    assert_eq!(path_of_uri("file://localhost/tmp/x").unwrap(), std::path::PathBuf::from("/tmp/x"));
    assert!(path_of_uri("http://example.org/x").is_none());
}
