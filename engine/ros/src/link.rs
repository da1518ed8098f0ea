//! The DDS side shared by the backend and the simulator server: one ros2-client context and
//! node, the domain id and service mapping resolved from settings and environment
//! (`ROS_DOMAIN_ID`, `RMW_IMPLEMENTATION`), QoS profiles, DDS names and discovery waits.
//!
//! Everything here is synchronous: ros2-client's non-blocking `take` / `receive_*` calls are
//! polled with short sleeps under explicit deadlines, so no call can hang (ros2-client 0.12's
//! `wait_for_service` can; see `FACTS.md`).

use bumble_bundle::ros2::{Reliability, Rmw, Ros2Settings};
use ros2_client::dds::rustdds::RTPSEntity as _;
use ros2_client::{
    Context, ContextOptions, Name, Node, NodeName, NodeOptions, QosProfile, ServiceMapping,
    qos::{Durability, History, Reliability as QosReliability},
};
use std::time::{Duration, Instant};

/// A failure to set up or use DDS.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct LinkError(pub String);

/// How long to sleep between polls.
pub const POLL: Duration = Duration::from_millis(2);

/// The domain id: the setting, else `ROS_DOMAIN_ID`, else 0.
pub fn domain_id(s: &Ros2Settings) -> Result<u16, LinkError> {
    if let Some(d) = s.domain_id {
        return check_domain(d);
    }
    match std::env::var("ROS_DOMAIN_ID") {
        Ok(v) if !v.trim().is_empty() => {
            let d: u16 = v.trim().parse().map_err(|_| {
                LinkError(format!(
                    "ROS_DOMAIN_ID=`{v}` is not a number; set it to the robot's domain (0–232)"
                ))
            })?;
            check_domain(d)
        }
        _ => Ok(0),
    }
}

fn check_domain(d: u16) -> Result<u16, LinkError> {
    if d > 232 {
        return Err(LinkError(format!(
            "ROS domain id {d} is out of range: DDS domains are 0–232 (ROS_DOMAIN_ID or ros2.domain_id)"
        )));
    }
    Ok(d)
}

/// The RMW whose request-id layout services use: the setting, else `RMW_IMPLEMENTATION`, else
/// Fast DDS (the default of Humble and Jazzy).
pub fn rmw(s: &Ros2Settings) -> Result<Rmw, LinkError> {
    if let Some(r) = s.rmw {
        return Ok(r);
    }
    match std::env::var("RMW_IMPLEMENTATION") {
        Ok(v) if !v.trim().is_empty() => Rmw::parse(&v).ok_or_else(|| {
            LinkError(format!(
                "RMW_IMPLEMENTATION=`{v}` is not one bumble knows: use rmw_fastrtps_cpp, rmw_cyclonedds_cpp or rmw_connextdds (or set ros2.rmw)"
            ))
        }),
        _ => Ok(Rmw::FastRtps),
    }
}

/// ros2-client's service mapping for an RMW.
pub fn service_mapping(r: Rmw) -> ServiceMapping {
    match r {
        Rmw::FastRtps => ServiceMapping::Enhanced,
        Rmw::CycloneDds => ServiceMapping::Cyclone,
        Rmw::Connext => ServiceMapping::Basic,
    }
}

/// Reliable, volatile, keep-last `depth`: services, actions, commands.
pub fn reliable(depth: usize) -> QosProfile {
    QosProfile::publisher_default()
        .reliability(QosReliability::Reliable {
            when_full: ros2_client::qos::WhenFull::Wait(Duration::from_millis(100)),
        })
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth })
}

/// Reliable, transient-local, keep-last `depth`: latched topics (`/tf_static`, status).
pub fn latched(depth: usize) -> QosProfile {
    reliable(depth).durability(Durability::TransientLocal)
}

/// Sensor subscription QoS.
pub fn sensor(r: Reliability, depth: usize) -> QosProfile {
    match r {
        Reliability::BestEffort => QosProfile::subscription_default()
            .durability(Durability::Volatile)
            .history(History::KeepLast { depth }),
        Reliability::Reliable => reliable(depth),
    }
}

/// Action client QoS (reliable everywhere, status latched as ROS servers publish it).
pub fn action_client_qos() -> ros2_client::action::ActionClientQosPolicies {
    ros2_client::action::ActionClientQosPolicies {
        goal_service: reliable(10),
        result_service: reliable(10),
        cancel_service: reliable(10),
        feedback_subscription: reliable(10),
        status_subscription: latched(1),
    }
}

/// Action server QoS.
pub fn action_server_qos() -> ros2_client::action::ActionServerQosPolicies {
    ros2_client::action::ActionServerQosPolicies {
        goal_service: reliable(10),
        result_service: reliable(10),
        cancel_service: reliable(10),
        feedback_publisher: reliable(10),
        status_publisher: latched(1),
    }
}

/// Parses an absolute or relative ROS name into ros2-client's [`Name`].
pub fn ros_name(full: &str) -> Result<Name, LinkError> {
    Name::parse(full).map_err(|e| LinkError(format!("`{full}` is not a ROS name: {e:?}")))
}

fn strip(name: &str) -> &str {
    name.strip_prefix('/').unwrap_or(name)
}

/// The DDS topic of a ROS topic (`/x` → `rt/x`).
pub fn dds_topic(name: &str) -> String {
    format!("rt/{}", strip(name))
}

/// The DDS request topic of a service (`/s` → `rq/sRequest`).
pub fn dds_request(service: &str) -> String {
    format!("rq/{}Request", strip(service))
}

/// The DDS reply topic of a service (`/s` → `rr/sReply`).
pub fn dds_reply(service: &str) -> String {
    format!("rr/{}Reply", strip(service))
}

/// The DDS request topic of an action's goal service.
pub fn dds_send_goal(action: &str) -> String {
    dds_request(&format!("{}/_action/send_goal", strip(action)))
}

/// One ROS 2 participant with one node.
pub struct Link {
    /// The context (DDS participant).
    pub context: Context,
    /// The node.
    pub node: Node,
    /// The domain.
    pub domain_id: u16,
    /// The RMW request-id layout.
    pub rmw: Rmw,
}

impl Link {
    /// Joins the domain with a node named `node_name` in `namespace`.
    pub fn new(s: &Ros2Settings, node_name: &str, namespace: &str) -> Result<Link, LinkError> {
        let domain_id = domain_id(s)?;
        let rmw = rmw(s)?;
        let context = Context::with_options(ContextOptions::new().domain_id(domain_id))
            .map_err(|e| LinkError(format!("cannot join ROS domain {domain_id}: {e:?}")))?;
        let name = NodeName::new(namespace, node_name).map_err(|e| {
            LinkError(format!(
                "node `{node_name}` in namespace `{namespace}` is not a valid ROS node name: {e:?}"
            ))
        })?;
        let mut node = context
            .new_node(name, NodeOptions::new().enable_rosout(false))
            .map_err(|e| LinkError(format!("cannot create node `{node_name}`: {e:?}")))?;
        if let Ok(spinner) = node.spinner() {
            // graph events and discovery info (so `ros2 node list` shows bumble)
            let _ = std::thread::Builder::new()
                .name("ros2-spinner".into())
                .spawn(move || {
                    let _ = futures::executor::block_on(spinner.spin());
                });
        }
        Ok(Link {
            context,
            node,
            domain_id,
            rmw,
        })
    }

    /// The service mapping of this link's RMW.
    pub fn mapping(&self) -> ServiceMapping {
        service_mapping(self.rmw)
    }

    /// How many remote writers publish on the DDS topic `dds_name`.
    pub fn remote_writers(&self, dds_name: &str) -> usize {
        let dp = self.context.domain_participant();
        let me = dp.guid().prefix;
        dp.discovered_writers()
            .iter()
            .filter(|w| {
                w.publication_topic_data.topic_name == dds_name
                    && w.publication_topic_data.key.prefix != me
            })
            .count()
    }

    /// How many remote readers subscribe to the DDS topic `dds_name`.
    pub fn remote_readers(&self, dds_name: &str) -> usize {
        let dp = self.context.domain_participant();
        let me = dp.guid().prefix;
        dp.discovered_readers()
            .iter()
            .filter(|r| {
                r.subscription_topic_data.topic_name == dds_name
                    && r.reader_proxy.remote_reader_guid.prefix != me
            })
            .count()
    }

    /// Waits until `ready()` or the timeout; true when ready.
    pub fn wait_until(&self, timeout: Duration, mut ready: impl FnMut() -> bool) -> bool {
        let end = Instant::now() + timeout;
        loop {
            if ready() {
                return true;
            }
            if Instant::now() >= end {
                return false;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }
}
