//! The robot's side of the interfaces bumble speaks: action endpoints that take goals and
//! answer them ([`Endpoint`], and [`Nav2Endpoint`] for Nav2's distro-dependent results) and
//! nav2's map server ([`MapServer`]). `bumble-ros-sim` builds the simulator served over ROS 2
//! from them; the DDS tests build their fake robots from them.

use crate::link::{self, Link, LinkError};
use crate::msg::*;
use crate::sensors;
use bumble_bundle::ros2::{Distro, Ros2Settings};
use ros2_client::action::{ActionServer, GetResultResponse, SendGoalResponse};
use ros2_client::action_msgs::{
    CancelGoalResponse, CancelGoalResponseEnum, GoalInfo, GoalStatus, GoalStatusArray,
    GoalStatusEnum,
};
use ros2_client::{Message, Publisher, Server};
use std::collections::BTreeMap;

type Srv<G, R, F> = ActionServer<G, R, F>;

struct Goals {
    /// goal id → (status, accepted stamp)
    statuses: Vec<GoalStatus>,
}

impl Goals {
    fn array(&self) -> GoalStatusArray {
        GoalStatusArray {
            status_list: self.statuses.clone(),
        }
    }
}

/// One action endpoint of a robot: its server, the results waiting for their `get_result`,
/// the goal statuses. Goals are executed when they arrive.
pub struct Endpoint<
    G: Message + Clone + 'static,
    R: Message + Clone + 'static,
    F: Message + 'static,
> {
    name: String,
    server: Srv<G, R, F>,
    results: BTreeMap<[u8; 16], (GoalStatusEnum, R)>,
    goals: Goals,
}

impl<G, R, F> Endpoint<G, R, F>
where
    G: Message + Clone + 'static,
    R: Message + Clone + 'static,
    F: Message + Clone + std::fmt::Debug + 'static,
{
    /// Serves the action `name` of type `ty` (`nav2_msgs/action/NavigateToPose`).
    pub fn new(link: &mut Link, name: &str, ty: &str) -> Result<Self, LinkError> {
        let (pkg, t) = split_type(ty).ok_or_else(|| LinkError(format!("bad type {ty}")))?;
        let mapping = link.mapping();
        let server = link
            .node
            .create_action_server(
                mapping,
                &link::ros_name(name)?,
                &action_type(pkg, t),
                link::action_server_qos(),
            )
            .map_err(|e| LinkError(format!("cannot serve the action {name}: {e:?}")))?;
        Ok(Endpoint {
            name: name.to_string(),
            server,
            results: BTreeMap::new(),
            goals: Goals {
                statuses: Vec::new(),
            },
        })
    }

    /// Takes new goals, runs `exec` on each (it returns the final status, result and an
    /// optional feedback), keeps the results for `get_result`; true when anything happened.
    pub fn poll(&mut self, mut exec: impl FnMut(G) -> (GoalStatusEnum, R, Option<F>)) -> bool {
        self.poll_or_reject(|g| Some(exec(g)))
    }

    /// [`Endpoint::poll`] where `exec` may reject a goal (None).
    pub fn poll_or_reject(
        &mut self,
        mut exec: impl FnMut(G) -> Option<(GoalStatusEnum, R, Option<F>)>,
    ) -> bool {
        let mut worked = false;
        while let Ok(Some((req, goal_req))) = self.server.receive_goal() {
            worked = true;
            let goal_id = goal_req.goal_id;
            let stamp = ros2_client::builtin_interfaces::Time::now();
            let executed = exec(goal_req.goal);
            let accepted = executed.is_some();
            sent(
                &self.name,
                "send_goal_response",
                self.server
                    .send_goal_response(req, SendGoalResponse { accepted, stamp }),
            );
            let Some((status, result, feedback)) = executed else {
                continue;
            };
            let info = GoalInfo { goal_id, stamp };
            if let Some(f) = feedback {
                sent(
                    &self.name,
                    "send_feedback",
                    self.server.send_feedback(goal_id, f),
                );
            }
            self.goals.statuses.push(GoalStatus {
                goal_info: info,
                status,
            });
            if self.goals.statuses.len() > 32 {
                self.goals.statuses.remove(0);
            }
            sent(
                &self.name,
                "send_goal_statuses",
                self.server.send_goal_statuses(self.goals.array()),
            );
            self.results
                .insert(*goal_id.uuid.as_bytes(), (status, result));
            tracing::info!(action = %self.name, ?status, "goal done");
        }
        while let Ok(Some((req, r))) = self.server.receive_result_request() {
            worked = true;
            if let Some((status, result)) = self.results.get(r.goal_id.uuid.as_bytes()) {
                sent(
                    &self.name,
                    "send_result",
                    self.server.send_result(
                        req,
                        GetResultResponse {
                            status: *status,
                            result: result.clone(),
                        },
                    ),
                );
            }
        }
        while let Ok(Some((req, _))) = self.server.receive_cancel_request() {
            worked = true;
            sent(
                &self.name,
                "send_cancel_response",
                self.server.send_cancel_response(
                    req,
                    CancelGoalResponse {
                        return_code: CancelGoalResponseEnum::GoalTerminated,
                        goals_canceling: Vec::new(),
                    },
                ),
            );
        }
        worked
    }
}

/// Logs a reply or status that could not be sent: the client then times out and says so, so a
/// robot-side send error is not an outcome of its own.
fn sent<T, E: std::fmt::Debug>(action: &str, what: &str, r: Result<T, E>) {
    if let Err(e) = r {
        tracing::warn!(action, "{what}: {e:?}");
    }
}

/// A Nav2 action whose result differs between distros: served with Jazzy's result `R`, or
/// with Humble's `H`, made from `R` (Humble's `NavigateToPose` result is empty, its behaviours
/// return only `total_elapsed_time`).
pub enum Nav2Endpoint<G, R, H, F>
where
    G: Message + Clone + 'static,
    R: Message + Clone + 'static,
    H: Message + Clone + 'static,
    F: Message + 'static,
{
    /// Jazzy's messages.
    Jazzy(Endpoint<G, R, F>),
    /// Humble's messages.
    Humble(Endpoint<G, H, F>, fn(&R) -> H),
}

/// A Nav2 behaviour (`Spin`, `DriveOnHeading`, `BackUp`) of either distro.
pub type Behavior<G, F> = Nav2Endpoint<G, BehaviorResult, BehaviorResultHumble, F>;

impl<G, R, H, F> Nav2Endpoint<G, R, H, F>
where
    G: Message + Clone + 'static,
    R: Message + Clone + 'static,
    H: Message + Clone + 'static,
    F: Message + Clone + std::fmt::Debug + 'static,
{
    /// Serves the action `name` of type `ty` with the messages of `distro`.
    pub fn new(
        link: &mut Link,
        name: &str,
        ty: &str,
        distro: Distro,
        humble: fn(&R) -> H,
    ) -> Result<Self, LinkError> {
        Ok(match distro {
            Distro::Jazzy => Nav2Endpoint::Jazzy(Endpoint::new(link, name, ty)?),
            Distro::Humble => Nav2Endpoint::Humble(Endpoint::new(link, name, ty)?, humble),
        })
    }

    /// [`Endpoint::poll`] with Jazzy's result, sent as the distro's.
    pub fn poll(&mut self, mut exec: impl FnMut(G) -> (GoalStatusEnum, R, Option<F>)) -> bool {
        match self {
            Nav2Endpoint::Jazzy(e) => e.poll(exec),
            Nav2Endpoint::Humble(e, humble) => {
                let humble = *humble;
                e.poll(|g| {
                    let (status, r, f) = exec(g);
                    (status, humble(&r), f)
                })
            }
        }
    }
}

/// nav2's map server for the simulator's floors: `load_map` takes a floor's map YAML path,
/// publishes that floor's map on `/map` (reliable, transient-local, as nav2's map_server does)
/// and then replies with the map's header and metadata but no cells. RustDDS (0.15.1) corrupts
/// every fragmented sample that carries inline QoS, which every ros2-client service reply does:
/// a reply larger than one datagram (~64 kB on loopback, ~1.4 kB on a 1500-byte-MTU LAN) never
/// arrives, while `/map`, a topic, fragments fine (docs/ros2.md, "Floors").
pub struct MapServer {
    name: String,
    server: Server<LoadMapRequest, LoadMapResponse>,
    map: Publisher<OccupancyGridMsg>,
}

impl MapServer {
    /// Serves `services.load_map` and publishes on `topics.map` of `s`.
    pub fn new(link: &mut Link, s: &Ros2Settings) -> Result<MapServer, LinkError> {
        let mapping = link.mapping();
        let server = link
            .node
            .create_server(
                mapping,
                &link::ros_name(&s.services.load_map)?,
                &srv_type("nav2_msgs", "LoadMap"),
                link::reliable(10),
                link::reliable(10),
            )
            .map_err(|e| LinkError(format!("cannot serve {}: {e:?}", s.services.load_map)))?;
        let map = sensors::publisher(
            link,
            &s.topics.map,
            "nav_msgs",
            "OccupancyGrid",
            &link::latched(1),
        )?;
        Ok(MapServer {
            name: s.services.load_map.clone(),
            server,
            map,
        })
    }

    /// Publishes `map` on `/map` (latched: late subscribers get it too).
    pub fn publish(&self, map: OccupancyGridMsg) -> Result<(), LinkError> {
        self.map
            .publish(map)
            .map_err(|e| LinkError(format!("publishing the map: {e:?}")))
    }

    /// Answers the waiting requests; `load(map_url)` gives that map, or None when there is no
    /// such map. True when a request was answered.
    pub fn poll(&mut self, mut load: impl FnMut(&str) -> Option<OccupancyGridMsg>) -> bool {
        let mut worked = false;
        while let Ok(Some((req, r))) = self.server.receive_request() {
            worked = true;
            let resp = match load(&r.map_url) {
                Some(mut map) => {
                    let stamp = Time::now();
                    map.header.stamp = stamp;
                    map.info.map_load_time = stamp;
                    if let Err(e) = self.publish(map.clone()) {
                        tracing::warn!("{}: {e}", self.name);
                    }
                    map.data = Vec::new();
                    LoadMapResponse {
                        map,
                        result: load_map_result::SUCCESS,
                    }
                }
                None => LoadMapResponse {
                    map: OccupancyGridMsg::default(),
                    result: load_map_result::MAP_DOES_NOT_EXIST,
                },
            };
            eprintln!("load_map {}: result {}", r.map_url, resp.result);
            if let Err(e) = self.server.send_response(req, resp) {
                tracing::warn!("{}: reply: {e:?}", self.name);
            }
        }
        worked
    }
}

/// A map as `nav_msgs/OccupancyGrid` in frame `map`, stamped now.
pub fn grid_msg(g: &bumble_geom::OccupancyGrid) -> OccupancyGridMsg {
    let (w, h) = (g.width(), g.height());
    let data = g.data().to_vec();
    let origin = g.origin();
    OccupancyGridMsg {
        header: Header {
            stamp: Time::now(),
            frame_id: "map".into(),
        },
        info: MapMetaData {
            map_load_time: Time::now(),
            resolution: g.resolution_m() as f32,
            width: w,
            height: h,
            origin: Pose::planar(origin),
        },
        data,
    }
}
