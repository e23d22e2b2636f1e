//! Feature tracks: the observations of each feature id in the frames still in the window.
//!
//! A track ends when its id is missing from a new frame. Ids are kept in a `BTreeMap`, so every
//! iteration (and so the filter) is deterministic.

use nalgebra::Vector3;
use std::collections::BTreeMap;
use vicalib_shared::dataset::FeatureObservation;
use vicalib_shared::sensors::MeasurementKind;

/// One observation: the frame (clone) it belongs to and the measurement `z` (rows of
/// [`MeasurementKind::stack`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackObservation {
    pub frame: u64,
    pub z: Vector3<f64>,
}

/// The open tracks, by feature id.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Tracks {
    tracks: BTreeMap<u64, Vec<TrackObservation>>,
}

impl Tracks {
    /// Adds the observations of `frame`, after moving the tracks that it ends (open before, not seen
    /// now) into `ended`, ascending by id.
    pub fn add_frame(
        &mut self,
        frame: u64,
        observations: &[FeatureObservation],
        kind: MeasurementKind,
        ended: &mut Vec<(u64, Vec<TrackObservation>)>,
    ) {
        ended.clear();
        let seen: std::collections::BTreeSet<u64> = observations.iter().map(|o| o.id).collect();
        let lost: Vec<u64> = self
            .tracks
            .keys()
            .filter(|id| !seen.contains(id))
            .copied()
            .collect();
        for id in lost {
            if let Some(track) = self.tracks.remove(&id) {
                ended.push((id, track));
            }
        }
        for o in observations {
            let z = kind.stack(o.range.unwrap_or(0.0), &o.uv);
            self.tracks
                .entry(o.id)
                .or_default()
                .push(TrackObservation { frame, z });
        }
    }

    /// Removes and returns the tracks with an observation in `frame`, ascending by id.
    pub fn take_observed_in(&mut self, frame: u64) -> Vec<(u64, Vec<TrackObservation>)> {
        let ids: Vec<u64> = self
            .tracks
            .iter()
            .filter(|(_, t)| t.iter().any(|o| o.frame == frame))
            .map(|(id, _)| *id)
            .collect();
        ids.into_iter()
            .filter_map(|id| self.tracks.remove(&id).map(|t| (id, t)))
            .collect()
    }

    /// Number of open tracks.
    pub fn len(&self) -> usize {
        self.tracks.len()
    }

    /// Whether no track is open.
    pub fn is_empty(&self) -> bool {
        self.tracks.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;

    fn obs(id: u64) -> FeatureObservation {
        FeatureObservation {
            id,
            uv: Vector2::new(id as f64, 2.0),
            range: None,
        }
    }

    #[test]
    fn tracks_end_when_missing_and_can_be_taken_by_frame() {
        let mut t = Tracks::default();
        let mut ended = Vec::new();
        t.add_frame(
            0,
            &[obs(1), obs(2), obs(3)],
            MeasurementKind::Bearing,
            &mut ended,
        );
        assert!(ended.is_empty());
        t.add_frame(
            1,
            &[obs(3), obs(1), obs(4)],
            MeasurementKind::Bearing,
            &mut ended,
        );
        assert_eq!(ended.len(), 1);
        assert_eq!(ended[0].0, 2);
        assert_eq!(ended[0].1.len(), 1);
        let taken = t.take_observed_in(0);
        assert_eq!(taken.iter().map(|x| x.0).collect::<Vec<_>>(), vec![1, 3]);
        assert_eq!(taken[0].1.len(), 2);
        assert_eq!(taken[0].1[1].z, nalgebra::Vector3::new(1.0, 2.0, 0.0));
        assert_eq!(t.len(), 1);
    }
}
