//! Calling ROS actions and services with deadlines: discovery first (a missing server is named,
//! never waited on forever), one goal, feedback collected while the result is polled, cancel on
//! request (Ctrl-C) or timeout.

use crate::link::{self, Link, LinkError, POLL};
use ros2_client::action::{ActionClient, GoalId};
use ros2_client::action_msgs::GoalStatusEnum;
use ros2_client::{Message, service::Client};
use std::time::{Duration, Instant};

/// How an action call ended when it did not produce a result.
#[derive(Debug, Clone, PartialEq)]
pub enum CallError {
    /// No server was discovered in time.
    NoServer(String),
    /// The server refused the goal.
    Rejected(String),
    /// No goal response, result or reply in time.
    Timeout(String),
    /// The caller asked to stop (Ctrl-C); the goal was cancelled.
    Cancelled(String),
    /// DDS failed.
    Dds(String),
}

impl std::fmt::Display for CallError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CallError::NoServer(m)
            | CallError::Rejected(m)
            | CallError::Timeout(m)
            | CallError::Cancelled(m)
            | CallError::Dds(m) => f.write_str(m),
        }
    }
}

/// Something that says whether the run should stop.
pub type CancelFlag = std::sync::Arc<dyn Fn() -> bool + Send + Sync>;

/// What to check when a server is missing.
pub fn missing_server(
    link: &Link,
    what: &str,
    name: &str,
    type_name: &str,
    waited: Duration,
) -> String {
    format!(
        "no {what} server `{name}` ({type_name}) was discovered on ROS_DOMAIN_ID={} within {:.0} s; check that it runs (`ros2 {what} list`), that ROS_DOMAIN_ID matches, that the RMW is {} (RMW_IMPLEMENTATION / ros2.rmw) and that the name is right in bumble.yaml's ros2: section",
        link.domain_id,
        waited.as_secs_f64(),
        link.rmw.as_str()
    )
}

/// How long a new endpoint needs to match peers that were discovered before it existed. A
/// request or message sent before that is lost (a reliable, volatile writer only delivers to
/// matched readers), and `wait_action_server` / `wait_service` see the peer already there.
pub const MATCH_PAUSE: Duration = Duration::from_millis(300);

/// Returns `endpoint` after [`MATCH_PAUSE`]: for clients and publishers created on first use.
pub fn settled<T>(endpoint: T) -> T {
    std::thread::sleep(MATCH_PAUSE);
    endpoint
}

/// Waits until an action server is discovered for `name`; after the first discovery pauses
/// briefly so the server's reply writer matches too (a reply sent before it matched is lost).
pub fn wait_action_server(
    link: &Link,
    name: &str,
    type_name: &str,
    timeout: Duration,
) -> Result<(), CallError> {
    let topic = link::dds_send_goal(name);
    if link.remote_readers(&topic) > 0 {
        return Ok(());
    }
    if !link.wait_until(timeout, || link.remote_readers(&topic) > 0) {
        return Err(CallError::NoServer(missing_server(
            link, "action", name, type_name, timeout,
        )));
    }
    std::thread::sleep(MATCH_PAUSE);
    Ok(())
}

/// Waits until a service server is discovered for `name` (see [`wait_action_server`]).
pub fn wait_service(
    link: &Link,
    name: &str,
    type_name: &str,
    timeout: Duration,
) -> Result<(), CallError> {
    let topic = link::dds_request(name);
    if link.remote_readers(&topic) > 0 {
        return Ok(());
    }
    if !link.wait_until(timeout, || link.remote_readers(&topic) > 0) {
        return Err(CallError::NoServer(missing_server(
            link, "service", name, type_name, timeout,
        )));
    }
    std::thread::sleep(MATCH_PAUSE);
    Ok(())
}

/// The end of an action goal.
#[derive(Debug, Clone)]
pub struct ActionEnd<R, F> {
    /// The final status.
    pub status: GoalStatusEnum,
    /// The result.
    pub result: R,
    /// Feedback messages received, in order (the last few).
    pub feedback: Vec<F>,
    /// How many feedback messages arrived.
    pub feedback_count: u64,
    /// Wall time from goal to result.
    pub elapsed: Duration,
}

/// Sends `goal` and waits for its result under `timeout`; cancels the goal when `cancel` says
/// so or the time is up.
pub fn run_action<G, R, F>(
    client: &ActionClient<G, R, F>,
    name: &str,
    goal: G,
    timeout: Duration,
    response_timeout: Duration,
    cancel: Option<&CancelFlag>,
    mut on_feedback: impl FnMut(&F),
) -> Result<ActionEnd<R, F>, CallError>
where
    G: Message + Clone + 'static,
    R: Message + Clone + 'static,
    F: Message + Clone + 'static,
{
    let t0 = Instant::now();
    let (req, goal_id) = client
        .send_goal(goal)
        .map_err(|e| CallError::Dds(format!("sending a goal to {name}: {e:?}")))?;
    let end = t0 + response_timeout;
    let accepted = loop {
        match client.receive_goal_response(req) {
            Ok(Some(r)) => break r.accepted,
            Ok(None) => {}
            Err(e) => return Err(CallError::Dds(format!("goal response from {name}: {e:?}"))),
        }
        if Instant::now() >= end {
            return Err(CallError::Timeout(format!(
                "{name} did not answer the goal within {:.0} s (the server is discovered: check the RMW request-id layout, ros2.rmw / RMW_IMPLEMENTATION)",
                response_timeout.as_secs_f64()
            )));
        }
        std::thread::sleep(POLL);
    };
    if !accepted {
        return Err(CallError::Rejected(format!("{name} rejected the goal")));
    }
    let result_req = client
        .request_result(goal_id)
        .map_err(|e| CallError::Dds(format!("requesting the result of {name}: {e:?}")))?;
    let deadline = t0 + timeout;
    let mut feedback = Vec::new();
    let mut feedback_count = 0u64;
    loop {
        while let Ok(Some(f)) = client.receive_feedback(goal_id) {
            feedback_count += 1;
            on_feedback(&f);
            feedback.push(f);
            if feedback.len() > 8 {
                feedback.remove(0);
            }
        }
        match client.receive_result(result_req) {
            Ok(Some((status, result))) => {
                return Ok(ActionEnd {
                    status,
                    result,
                    feedback,
                    feedback_count,
                    elapsed: t0.elapsed(),
                });
            }
            Ok(None) => {}
            Err(e) => return Err(CallError::Dds(format!("result of {name}: {e:?}"))),
        }
        if cancel.is_some_and(|c| c()) {
            cancel_goal(client, goal_id);
            return Err(CallError::Cancelled(format!(
                "interrupted: the goal on {name} was cancelled"
            )));
        }
        if Instant::now() >= deadline {
            cancel_goal(client, goal_id);
            return Err(CallError::Timeout(format!(
                "{name} gave no result within {:.0} s; the goal was cancelled",
                timeout.as_secs_f64()
            )));
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn cancel_goal<G, R, F>(client: &ActionClient<G, R, F>, goal_id: GoalId)
where
    G: Message + Clone + 'static,
    R: Message + Clone + 'static,
    F: Message + 'static,
{
    if let Ok(req) = client.cancel_goal(goal_id) {
        let end = Instant::now() + Duration::from_secs(2);
        while Instant::now() < end {
            if let Ok(Some(_)) = client.receive_cancel_response(req) {
                return;
            }
            std::thread::sleep(POLL);
        }
    }
}

/// Calls a service once and waits for the reply under `timeout`; a request whose reply is
/// lost (the first reply may be, see [`wait_service`]) is sent once more.
pub fn call_service<Q, A>(
    client: &Client<Q, A>,
    name: &str,
    request: Q,
    timeout: Duration,
) -> Result<A, CallError>
where
    Q: Message + Clone + 'static,
    A: Message + 'static,
{
    match call_service_or(client, name, request, timeout, || None::<()>)? {
        Answer::Reply(a) => Ok(a),
        Answer::Other(()) => Err(CallError::Dds(format!("{name}: no reply"))),
    }
}

/// How a call ended: its reply, or what `other` saw first.
#[derive(Debug, Clone, PartialEq)]
pub enum Answer<A, T> {
    /// The service's reply.
    Reply(A),
    /// Another sign that the request was carried out.
    Other(T),
}

/// [`call_service`] that also ends when `other()` returns something (e.g. a topic the server
/// publishes on when it has done what was asked), whichever comes first.
pub fn call_service_or<Q, A, T>(
    client: &Client<Q, A>,
    name: &str,
    request: Q,
    timeout: Duration,
    mut other: impl FnMut() -> Option<T>,
) -> Result<Answer<A, T>, CallError>
where
    Q: Message + Clone + 'static,
    A: Message + 'static,
{
    let deadline = Instant::now() + timeout;
    let half = timeout / 2;
    for attempt in 0..2 {
        let req = client
            .send_request(request.clone())
            .map_err(|e| CallError::Dds(format!("calling {name}: {e:?}")))?;
        let end = if attempt == 0 {
            Instant::now() + half
        } else {
            deadline
        };
        loop {
            match client.receive_response() {
                Ok(Some((id, resp))) if id == req => return Ok(Answer::Reply(resp)),
                Ok(Some(_)) | Ok(None) => {}
                Err(e) => return Err(CallError::Dds(format!("reply of {name}: {e:?}"))),
            }
            if let Some(t) = other() {
                return Ok(Answer::Other(t));
            }
            if Instant::now() >= end {
                break;
            }
            std::thread::sleep(POLL);
        }
    }
    Err(CallError::Timeout(format!(
        "{name} did not reply within {:.0} s (the server is discovered: check the RMW request-id layout, ros2.rmw / RMW_IMPLEMENTATION)",
        timeout.as_secs_f64()
    )))
}

/// Creates an action client.
pub fn action_client<G, R, F>(
    link: &mut Link,
    name: &str,
    type_name: &str,
) -> Result<ActionClient<G, R, F>, LinkError>
where
    G: Message + Clone + 'static,
    R: Message + Clone + 'static,
    F: Message + 'static,
{
    let (pkg, ty) = crate::msg::split_type(type_name)
        .ok_or_else(|| LinkError(format!("`{type_name}` is not a pkg/action/Type name")))?;
    let mapping = link.mapping();
    link.node
        .create_action_client(
            mapping,
            &link::ros_name(name)?,
            &crate::msg::action_type(pkg, ty),
            link::action_client_qos(),
        )
        .map_err(|e| LinkError(format!("cannot create the action client {name}: {e:?}")))
}

/// Creates a service client.
pub fn service_client<Q, A>(
    link: &mut Link,
    name: &str,
    type_name: &str,
) -> Result<Client<Q, A>, LinkError>
where
    Q: Message + Clone + 'static,
    A: Message + 'static,
{
    let (pkg, ty) = crate::msg::split_type(type_name)
        .ok_or_else(|| LinkError(format!("`{type_name}` is not a pkg/srv/Type name")))?;
    let mapping = link.mapping();
    link.node
        .create_client(
            mapping,
            &link::ros_name(name)?,
            &crate::msg::srv_type(pkg, ty),
            link::reliable(10),
            link::reliable(10),
        )
        .map_err(|e| LinkError(format!("cannot create the service client {name}: {e:?}")))
}
