//! The controller in this process as a [`PolicyEndpoint`]: the policy of `--via inproc` and
//! `--via ipc`, and of replay. (A `policy-runtime run` process is the other policy endpoint:
//! the sim-server reaches it over iceoryx2.)

use crate::controller::{Controller, ControllerError};
use shared_types::episode::{EpisodeView, PolicyEndpoint};
use shared_types::sample::SensorSample;
use shared_types::NUM_JOINTS;

/// Works with any sim endpoint: the controller sees only the samples.
impl<S: ?Sized> PolicyEndpoint<S> for Controller {
    type Error = ControllerError;

    /// Clears the counters and observation statistics (the gait's time comes from the
    /// sample's step, which the reset zeroes).
    fn begin(&mut self, _episode: &EpisodeView<'_, S>) -> Result<(), ControllerError> {
        self.reset();
        Ok(())
    }

    fn act(
        &mut self,
        sample: &SensorSample,
        _episode: &EpisodeView<'_, S>,
    ) -> Result<[f64; NUM_JOINTS], ControllerError> {
        self.step(sample)
    }
}
