//! The hardware adapter FMU for the swimming rig (`aquarium_adapter`): it stands in
//! for the real aquarium (foot servo, sled servo and normal-force sensor). Its
//! inputs are the frog's torque on the foot and the body (sled) velocity, its
//! outputs the foot's angle, rate, normal force and hydrodynamic moment, named as
//! the aquarium FMU's, so an experiment swaps the virtual aquarium for the real one
//! by changing the instance's FMU. The model is `hardware_adapter::adapter`.

use fmu_kit::{DefaultExperiment, ModelInfo};
use hardware_adapter::adapter::{Adapter, OfflinePreset, OfflineRobot, RigFmu};
use hardware_adapter::rigs::{AQUARIUM, Rig};

#[derive(Debug, Clone, Copy)]
pub struct AquariumRig;

impl RigFmu for AquariumRig {
    const RIG: Rig = AQUARIUM;
    const INFO: ModelInfo = ModelInfo {
        model_identifier: "aquarium_adapter",
        model_name: "Hardware adapter: the swimming rig (aquarium) over UDP",
        description: "Stands in for the aquarium: sends the muscle's torque on the foot and the body velocity to the rig (or its emulator) at every step and outputs the foot's angle, rate and normal force",
        author: "bio-robotics co-simulation toolkit",
        version: env!("CARGO_PKG_VERSION"),
        default_experiment: DefaultExperiment {
            start_time: 0.0,
            stop_time: 0.05,
            step_size: 1e-4,
            tolerance: None,
        },
    };
    const OFFLINE_PRESET: OfflinePreset = OfflinePreset {
        description: "Offline: the foot of the emulated aquarium (0-3: aspect ratio 0.74, 1.4, 2.9, 4.9)",
        default: 1,
        max: 3,
    };
    fn offline(preset: i32) -> Result<Box<dyn OfflineRobot>, String> {
        robot_emulator::offline_robot("aquarium", "--foot", preset)
    }
}

pub type AquariumAdapter = Adapter<AquariumRig>;

fmu_kit::export_fmu!(AquariumAdapter);
