//! A timestamp's detections made ready for a solve, once: each camera's observation on the
//! solve's camera order (an empty one for a silent camera), each camera's crop (image →
//! pointmap pixels), and every person's views at those crops ([`people_views`]). The cold
//! solve, the warm joint solve and the keypoints-only solve all take a [`PreparedFrame`], so
//! a sequence prepares each timestamp in one place and hands the same views on.

use super::humans::{people_views, PersonViews};
use super::solution::ColdSolution;
use crate::observation::{CameraObservation, Frame, PairPointmap};

/// A timestamp's detections on a camera order, at a set of crops.
#[derive(Debug, Clone, PartialEq)]
pub struct PreparedFrame {
    /// The solve's cameras, in its order.
    pub camera_ids: Vec<String>,
    /// Each camera's observation, in `camera_ids` order (no people and size 0 for a camera
    /// the timestamp has no observation of).
    pub cameras: Vec<CameraObservation>,
    /// Each camera's crop, image → pointmap pixels (`[sx, sy, ox, oy]`: pointmap = s · image − o).
    pub crops: Vec<[f64; 4]>,
    /// The pointmaps' `(width, height)`: a keypoint outside it counts as unseen.
    pub pointmap_size: (usize, usize),
    /// Every person's views at `crops`, in order of first appearance over the cameras.
    pub people: Vec<PersonViews>,
}

impl PreparedFrame {
    /// `frame`'s detections on `camera_ids`' order at `crops`, for pointmaps of
    /// `pointmap_size`. Cameras of `frame` outside `camera_ids` are left out.
    pub fn new(
        frame: &Frame,
        camera_ids: &[String],
        crops: Vec<[f64; 4]>,
        pointmap_size: (usize, usize),
    ) -> Self {
        Self::from_cameras(aligned_cameras(frame, camera_ids), crops, pointmap_size)
    }

    /// `frame`'s detections on `camera_ids`' order at the crops of `pointmaps` (each camera's
    /// from a pair in which it is the first view), for a joint solve of those pointmaps.
    pub fn at_pointmaps(frame: &Frame, camera_ids: &[String], pointmaps: &[PairPointmap]) -> Self {
        let size = pointmaps
            .first()
            .map_or((0, 0), |p| (p.width as usize, p.height as usize));
        Self::new(
            frame,
            camera_ids,
            crops_from_pointmaps(camera_ids, pointmaps),
            size,
        )
    }

    /// A frame's detections on its own camera order at its own pointmaps' crops: what a cold
    /// solve of the frame alone takes.
    pub fn of_frame(frame: &Frame) -> Self {
        let ids: Vec<String> = frame.cameras.iter().map(|c| c.camera_id.clone()).collect();
        Self::at_pointmaps(frame, &ids, &frame.pointmaps)
    }

    /// `frame`'s detections on a solution's cameras and crops: what a keypoints-only solve on
    /// that solution's scene takes.
    pub fn on_solution(frame: &Frame, solution: &ColdSolution) -> Self {
        Self::new(
            frame,
            &solution.problem.camera_ids,
            solution.crops.clone(),
            solution.problem.pointmap_size(),
        )
    }

    /// The same detections at other crops (a rig whose pointmaps' crops changed).
    pub fn at_crops(&self, crops: Vec<[f64; 4]>, pointmap_size: (usize, usize)) -> Self {
        Self::from_cameras(self.cameras.clone(), crops, pointmap_size)
    }

    /// Whether these detections are prepared on `solution`'s cameras and crops.
    pub fn is_on(&self, solution: &ColdSolution) -> bool {
        self.camera_ids == solution.problem.camera_ids
            && self.crops == solution.crops
            && self.pointmap_size == solution.problem.pointmap_size()
    }

    fn from_cameras(
        cameras: Vec<CameraObservation>,
        crops: Vec<[f64; 4]>,
        pointmap_size: (usize, usize),
    ) -> Self {
        let people = people_views(&cameras, &crops, pointmap_size);
        Self {
            camera_ids: cameras.iter().map(|c| c.camera_id.clone()).collect(),
            cameras,
            crops,
            pointmap_size,
            people,
        }
    }
}

/// Each camera's crop, from a pair in which it is the first view (the identity for a camera
/// that is first in none).
pub fn crops_from_pointmaps(camera_ids: &[String], pointmaps: &[PairPointmap]) -> Vec<[f64; 4]> {
    camera_ids
        .iter()
        .map(|id| {
            pointmaps
                .iter()
                .find(|p| &p.camera_i == id)
                .map_or([1.0, 1.0, 0.0, 0.0], |p| p.crop.map(f64::from))
        })
        .collect()
}

/// The frame's observations in the order of `ids`; an empty one (no people, size 0) for a
/// camera the frame lacks. Cameras outside `ids` are left out.
pub fn aligned_cameras(frame: &Frame, ids: &[String]) -> Vec<CameraObservation> {
    ids.iter()
        .map(|id| {
            frame
                .cameras
                .iter()
                .find(|c| &c.camera_id == id)
                .cloned()
                .unwrap_or_else(|| CameraObservation {
                    camera_id: id.clone(),
                    width: 0,
                    height: 0,
                    people: Vec::new(),
                    image: None,
                })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::body::BodyModel;
    use crate::sim::{PointmapSize, SimConfig, Simulation};

    /// A frame's own preparation is the views its cameras give at its pointmaps' crops; on
    /// another order the same people appear, their views renumbered by the new order; a
    /// camera the frame lacks contributes no views.
    #[test]
    fn preparation_follows_the_camera_order() {
        let body = BodyModel::open_body().unwrap();
        let mut config = SimConfig::preset("rig4").unwrap();
        config.seconds = 0.0;
        config.images = false;
        config.pointmap_size = PointmapSize::Fixed {
            width: 64,
            height: 36,
        };
        let frame = Simulation::new(config, &body, 2)
            .unwrap()
            .frame(0)
            .unwrap()
            .frame;
        let own = PreparedFrame::of_frame(&frame);
        let ids: Vec<String> = frame.cameras.iter().map(|c| c.camera_id.clone()).collect();
        assert_eq!(own.camera_ids, ids);
        assert_eq!(own.pointmap_size, (64, 36));
        let direct = people_views(
            &frame.cameras,
            &crops_from_pointmaps(&ids, &frame.pointmaps),
            (64, 36),
        );
        assert_eq!(own.people, direct);
        assert!(!own.people.is_empty());

        let mut reversed = ids.clone();
        reversed.reverse();
        reversed.push("absent".into());
        let other = PreparedFrame::at_pointmaps(&frame, &reversed, &frame.pointmaps);
        assert_eq!(other.cameras.len(), ids.len() + 1);
        assert!(other.cameras[ids.len()].people.is_empty());
        assert_eq!(other.crops[ids.len()], [1.0, 1.0, 0.0, 0.0]);
        for person in &own.people {
            let moved = other
                .people
                .iter()
                .find(|p| p.person_id == person.person_id)
                .unwrap();
            assert_eq!(moved.views.len(), person.views.len());
            for view in &person.views {
                let c = ids.len() - 1 - view.camera;
                let same = moved.views.iter().find(|v| v.camera == c).unwrap();
                assert_eq!(same.keypoints, view.keypoints);
            }
        }
    }
}
