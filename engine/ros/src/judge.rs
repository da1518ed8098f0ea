//! The task verdict over ROS: the simulator served with `bumble sim serve --ros2` latches it
//! on `/bumble/task_outcome` (`std_msgs/String`, JSON [`crate::msg::TaskOutcome`]). A real
//! robot has no simulator judge; then the verdict says so.

use crate::link::{Link, LinkError};
use crate::msg::{StringMsg, TaskOutcome};
use bumble_bundle::ros2::Ros2Settings;
use bumble_core::{Judgement, SuccessJudge};
use ros2_client::Subscription;
use std::time::{Duration, Instant};

/// Reads the latched verdict.
pub struct RosJudge {
    link: Link,
    sub: Subscription<StringMsg>,
    topic: String,
    latest: Option<TaskOutcome>,
}

impl RosJudge {
    /// Subscribes to the verdict topic.
    pub fn new(s: &Ros2Settings) -> Result<RosJudge, LinkError> {
        let mut link = Link::new(s, &format!("{}_judge", s.node_name), &s.namespace)?;
        let topic = s.topics.task_outcome.clone();
        let sub = crate::sensors::subscribe(
            &mut link,
            &topic,
            "std_msgs",
            "String",
            &crate::link::latched(1),
        )?;
        Ok(RosJudge {
            link,
            sub,
            topic,
            latest: None,
        })
    }
}

impl SuccessJudge for RosJudge {
    fn judge(&mut self) -> Judgement {
        let dds = crate::link::dds_topic(&self.topic);
        let end = Instant::now() + Duration::from_secs(3);
        let mut got = false;
        while Instant::now() < end {
            while let Ok(Some((m, _))) = self.sub.take() {
                if let Ok(o) = serde_json::from_str::<TaskOutcome>(&m.data) {
                    self.latest = Some(o);
                    got = true;
                }
            }
            if got || (self.link.remote_writers(&dds) == 0 && self.latest.is_some()) {
                break;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        match &self.latest {
            Some(o) => Judgement {
                success: o.success,
                detail: format!("{} (from {})", o.detail, self.topic),
            },
            None => Judgement {
                success: false,
                detail: format!(
                    "no verdict on {}: a real robot has no simulator judge; check the task yourself",
                    self.topic
                ),
            },
        }
    }
}
