//! A slave made of closures, for testing algorithms without any FMU (as libcosim
//! does): Real inputs at value references `0..n_inputs`, Real outputs after them.

use crate::slave::{Slave, SlaveError, SlaveResult, StateId, StepOutcome};

type StepFn = Box<dyn FnMut(&mut Vec<f64>, &[f64], f64, f64) -> StepOutcome + Send>;
type OutputFn = Box<dyn Fn(&[f64], &[f64], &mut [f64]) + Send>;

pub struct MockSlave {
    name: String,
    pub inputs: Vec<f64>,
    pub outputs: Vec<f64>,
    pub state: Vec<f64>,
    step: StepFn,
    output: OutputFn,
    saved: Vec<(Vec<f64>, Vec<f64>)>,
    pub can_save: bool,
    /// `do_step` fails with an fmi2Error-like error from this time on.
    pub fail_at: Option<f64>,
    /// Number of `do_step` calls.
    pub steps: usize,
}

impl MockSlave {
    /// `step(state, inputs, t, h)` advances the state over `[t, t+h]` with the inputs
    /// held; `output(state, inputs, outputs)` computes the outputs.
    pub fn new(
        name: &str,
        n_inputs: usize,
        n_outputs: usize,
        state: Vec<f64>,
        step: impl FnMut(&mut Vec<f64>, &[f64], f64, f64) -> StepOutcome + Send + 'static,
        output: impl Fn(&[f64], &[f64], &mut [f64]) + Send + 'static,
    ) -> Self {
        let mut m = MockSlave {
            name: name.to_owned(),
            inputs: vec![0.0; n_inputs],
            outputs: vec![0.0; n_outputs],
            state,
            step: Box::new(step),
            output: Box::new(output),
            saved: Vec::new(),
            can_save: true,
            fail_at: None,
            steps: 0,
        };
        m.refresh();
        m
    }

    /// Value reference of input `i`.
    pub fn input(i: usize) -> u32 {
        i as u32
    }

    /// Value reference of output `k` of a slave with `n_inputs` inputs.
    pub fn output(n_inputs: usize, k: usize) -> u32 {
        (n_inputs + k) as u32
    }

    fn refresh(&mut self) {
        (self.output)(&self.state, &self.inputs, &mut self.outputs);
    }

    fn err(&self, function: &str, message: String) -> SlaveError {
        SlaveError::new(&self.name, function, "fmi2Error", message)
    }
}

impl Slave for MockSlave {
    fn name(&self) -> &str {
        &self.name
    }
    fn setup_experiment(&mut self, _: f64, _: Option<f64>, _: Option<f64>) -> SlaveResult<()> {
        Ok(())
    }
    fn enter_initialization_mode(&mut self) -> SlaveResult<()> {
        Ok(())
    }
    fn exit_initialization_mode(&mut self) -> SlaveResult<()> {
        self.refresh();
        Ok(())
    }
    fn get_real(&mut self, vrs: &[u32], out: &mut [f64]) -> SlaveResult<()> {
        let n = self.inputs.len();
        for (o, &vr) in out.iter_mut().zip(vrs) {
            let vr = vr as usize;
            *o = if vr < n {
                self.inputs[vr]
            } else {
                *self
                    .outputs
                    .get(vr - n)
                    .ok_or_else(|| self.err("fmi2GetReal", format!("no variable {vr}")))?
            };
        }
        Ok(())
    }
    fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> SlaveResult<()> {
        for (&vr, &x) in vrs.iter().zip(values) {
            let slot = self.inputs.get_mut(vr as usize);
            match slot {
                Some(s) => *s = x,
                None => {
                    return Err(self.err(
                        "fmi2SetReal",
                        format!("value reference {vr} is not an input"),
                    ));
                }
            }
        }
        self.refresh();
        Ok(())
    }
    fn get_integer(&mut self, _: &[u32], _: &mut [i32]) -> SlaveResult<()> {
        Err(self.err("fmi2GetInteger", "the mock has Real variables only".into()))
    }
    fn set_integer(&mut self, _: &[u32], _: &[i32]) -> SlaveResult<()> {
        Err(self.err("fmi2SetInteger", "the mock has Real variables only".into()))
    }
    fn get_boolean(&mut self, _: &[u32], _: &mut [bool]) -> SlaveResult<()> {
        Err(self.err("fmi2GetBoolean", "the mock has Real variables only".into()))
    }
    fn set_boolean(&mut self, _: &[u32], _: &[bool]) -> SlaveResult<()> {
        Err(self.err("fmi2SetBoolean", "the mock has Real variables only".into()))
    }
    fn set_string(&mut self, _: &[u32], _: &[&str]) -> SlaveResult<()> {
        Err(self.err("fmi2SetString", "the mock has Real variables only".into()))
    }
    fn do_step(&mut self, t: f64, h: f64) -> SlaveResult<StepOutcome> {
        if self.fail_at.is_some_and(|f| t + h > f) {
            return Err(self.err("fmi2DoStep", "deliberate failure".into()).at(t));
        }
        self.steps += 1;
        let outcome = (self.step)(&mut self.state, &self.inputs, t, h);
        self.refresh();
        Ok(outcome)
    }
    fn can_save_state(&self) -> bool {
        self.can_save
    }
    fn save_state(&mut self, into: Option<StateId>) -> SlaveResult<StateId> {
        let snapshot = (self.state.clone(), self.inputs.clone());
        match into {
            Some(id) => {
                self.saved[id.0] = snapshot;
                Ok(id)
            }
            None => {
                self.saved.push(snapshot);
                Ok(StateId(self.saved.len() - 1))
            }
        }
    }
    fn restore_state(&mut self, id: StateId) -> SlaveResult<()> {
        let (s, u) = self.saved[id.0].clone();
        self.state = s;
        self.inputs = u;
        self.refresh();
        Ok(())
    }
    fn terminate(&mut self) -> SlaveResult<()> {
        Ok(())
    }
}
