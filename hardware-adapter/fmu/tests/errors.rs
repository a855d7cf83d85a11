//! The adapter's failures say what was wrong and what to do: a local address that
//! is not ip:port, and a robot that does not answer the hello.

use fmu_kit::Status;
use fmu_kit::testing::Harness;
use robot_adapter::RobotAdapter;

fn adapter(local: &str, port: i32) -> (Harness<RobotAdapter>, Status) {
    let mut h = Harness::<RobotAdapter>::new("adapter");
    let v = h.vars();
    assert_eq!(h.instance.setup_experiment(None, 0.0, None), Status::Ok);
    assert_eq!(h.instance.enter_initialization_mode(), Status::Ok);
    assert_eq!(
        h.instance
            .set_string(&[v.local_address.value_reference()], &[Some(local)]),
        Status::Ok
    );
    assert_eq!(
        h.instance
            .set_integer(&[v.robot_port.value_reference()], &[port]),
        Status::Ok
    );
    assert_eq!(h.instance.exit_initialization_mode(), Status::Ok);
    let status = h.instance.do_step(0.0, 1e-3, false);
    (h, status)
}

#[test]
fn a_bad_local_address_is_named() {
    let (h, status) = adapter("localhost", 50_100);
    assert_eq!(status, Status::Error);
    let p = h.problems().join("\n");
    assert!(
        p.contains("local.address \"localhost\" is not ip:port (e.g. 127.0.0.1:0)"),
        "{p}"
    );
}

#[test]
fn a_robot_that_does_not_answer_is_named_with_what_to_check() {
    // A bound socket nobody reads: the hello goes unanswered (waits 50 x reply_timeout = 0.1 s).
    let silent = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let port = silent.local_addr().unwrap().port() as i32;
    let (h, status) = adapter("127.0.0.1:0", port);
    assert_eq!(status, Status::Error);
    let p = h.problems().join("\n");
    assert!(
        p.contains(&format!("connecting to the robot at 127.0.0.1:{port}"))
            && p.contains("did not answer")
            && p.contains("hellos within")
            && p.contains("is it running")
            && p.contains("another master"),
        "{p}"
    );
}
