//! The hardware adapter FMU for the reverse-haptics rig (`robot_adapter`): it stands
//! in for the robot in an experiment. Its inputs are the rig's command channels
//! (the model's foot-tip target pose and rates) and its outputs the reply channels
//! (the measured wrench at the foot and the foot's measured pose and rates), named
//! as the manipulator FMU's, so an experiment swaps the simulated robot for the real
//! one by changing the instance's FMU. The model is `hardware_adapter::adapter`.

use fmu_kit::{DefaultExperiment, ModelInfo};
use hardware_adapter::adapter::{Adapter, OfflinePreset, OfflineRobot, RigFmu};
use hardware_adapter::rigs::{MANIPULATOR, Rig};

#[derive(Debug, Clone, Copy)]
pub struct ManipulatorRig;

impl RigFmu for ManipulatorRig {
    const RIG: Rig = MANIPULATOR;
    const INFO: ModelInfo = ModelInfo {
        model_identifier: "robot_adapter",
        model_name: "Hardware adapter: the reverse-haptics robot over UDP",
        description: "Stands in for the robot: sends the model's foot-tip target to the robot (or its emulator) at every step and outputs the measured wrench and pose",
        author: "bio-robotics co-simulation toolkit",
        version: env!("CARGO_PKG_VERSION"),
        default_experiment: DefaultExperiment {
            start_time: 0.0,
            stop_time: 0.2,
            step_size: 1e-3,
            tolerance: None,
        },
    };
    const OFFLINE_PRESET: OfflinePreset = OfflinePreset {
        description: "Offline: the substrate the emulated robot presses (0 rubber, 1 cardboard, 2 foam, 3 turf, 4 sponge)",
        default: 0,
        max: 4,
    };
    fn offline(preset: i32) -> Result<Box<dyn OfflineRobot>, String> {
        robot_emulator::offline_robot("manipulator", "--substrate", preset)
    }
}

pub type RobotAdapter = Adapter<ManipulatorRig>;

fmu_kit::export_fmu!(RobotAdapter);

#[cfg(test)]
mod state_tests {
    use super::RobotAdapter;
    use fmu_kit::testing::Harness;

    /// The adapter declares no FMU state, and refuses the state functions with why:
    /// a restored state cannot roll the robot back.
    #[test]
    fn the_adapter_declares_and_refuses_fmu_state() {
        let mut h = Harness::<RobotAdapter>::new("robot");
        // The committed XML (the staleness test keeps it what the table generates).
        let dir = fmu_kit::testing::modeldescriptions_dir(env!("CARGO_MANIFEST_DIR"));
        let xml = std::fs::read_to_string(dir.join("robot_adapter.xml")).unwrap();
        assert!(
            xml.contains(r#"canGetAndSetFMUstate="false" canSerializeFMUstate="false""#),
            "{xml}"
        );
        assert!(h.instance.get_fmu_state().is_err());
        let problems = h.problems().join("\n");
        assert!(
            problems.contains("fmi2GetFMUstate")
                && problems.contains("cannot roll back")
                && problems.contains("canGetAndSetFMUstate is false"),
            "{problems}"
        );
    }

    /// offline = true: the adapter runs alone, against the robot it emulates in
    /// process, every reply on time (lock-step); the robot presses the substrate.
    #[test]
    fn offline_it_runs_alone_against_its_emulated_robot() {
        let mut h = Harness::<RobotAdapter>::new("robot");
        let v = h.vars();
        let i = &mut h.instance;
        i.setup_experiment(None, 0.0, Some(0.05));
        i.enter_initialization_mode();
        i.set_boolean(&[v.offline.value_reference()], &[1]);
        i.exit_initialization_mode();
        let z = v.commands[1].expect("target.z");
        let fz = v.replies[1].expect("wrench.fz");
        let mut felt = 0.0f64;
        for k in 0..50 {
            h.set(z, -3e-3 * f64::from(k) / 50.0);
            h.step(1e-3);
            felt = felt.max(h.get(fz).abs());
        }
        assert_eq!(h.get_integer(v.on_time), 50);
        assert_eq!(h.get_integer(v.losses), 0);
        assert!(felt > 0.01, "the robot felt {felt} N");
        let status = h.get_integer(v.status);
        assert_eq!(status & 8, 0, "no emergency stop: {status}");
    }
}
