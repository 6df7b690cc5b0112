//! The HTTP/JSON API. Every request gets a request id (the client's `X-Request-Id` if it sent a sane one),
//! which the response header, error bodies and logs carry. Tokens are checked before any handler runs: no
//! token → 401, a read token on a command → 403; neither reaches the robot thread.

use crate::auth::{Scope, TokenFile};
use crate::backend::BackendError;
use crate::plan::PlanRequest;
use crate::robot::Command;
use crate::state::{Lease, Mode, Shared};
use axum::extract::{Path, Request, State};
use axum::http::{HeaderMap, HeaderValue, StatusCode};
use axum::middleware::{self, Next};
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use axum::{Extension, Json, Router};
use base64::Engine as _;
use serde_json::{Value, json};
use std::sync::Arc;
use std::sync::mpsc;
use std::time::Instant;
use tokio::sync::oneshot;
use tokio_stream::StreamExt as _;

#[derive(Clone)]
pub struct App {
    pub shared: Arc<Shared>,
    pub tokens: Arc<TokenFile>,
    pub robot: mpsc::Sender<Command>,
    /// The query engine for `rgbd` plans (`--memory`); `None`: such plans are refused.
    pub perception: Option<Arc<crate::perceive::Perception>>,
}

#[derive(Debug, Clone)]
pub struct RequestId(pub String);

#[derive(Debug, Clone)]
pub struct Principal {
    pub token_id: String,
    pub scope: Scope,
}

/// An error answer: status, message, the request id.
pub struct ApiError {
    status: StatusCode,
    msg: String,
    request_id: String,
    extra: Option<Value>,
}

impl ApiError {
    fn new(status: StatusCode, rid: &RequestId, msg: impl Into<String>) -> Self {
        ApiError { status, msg: msg.into(), request_id: rid.0.clone(), extra: None }
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        tracing::info!(request_id = %self.request_id, status = self.status.as_u16(), error = %self.msg, "refused");
        let mut body = json!({"error": self.msg, "request_id": self.request_id});
        if let Some(x) = self.extra {
            body["detail"] = x;
        }
        (self.status, Json(body)).into_response()
    }
}

fn backend_error(rid: &RequestId, e: BackendError) -> ApiError {
    match e {
        BackendError::Unplannable(m) => ApiError::new(StatusCode::UNPROCESSABLE_ENTITY, rid, m),
        e => ApiError::new(StatusCode::INTERNAL_SERVER_ERROR, rid, e.to_string()),
    }
}

type ApiResult = Result<Json<Value>, ApiError>;

async fn request_id(mut req: Request, next: Next) -> Response {
    let given = req.headers().get("x-request-id").and_then(|v| v.to_str().ok()).filter(|s| {
        !s.is_empty() && s.len() <= 64 && s.chars().all(|c| c.is_ascii_alphanumeric() || "-_.:".contains(c))
    });
    let id = given.map(str::to_string).unwrap_or_else(|| format!("req-{:016x}", rand::random::<u64>()));
    req.extensions_mut().insert(RequestId(id.clone()));
    let (method, path) = (req.method().clone(), req.uri().path().to_string());
    let t0 = Instant::now();
    let mut resp = next.run(req).await;
    tracing::info!(request_id = %id, %method, %path, status = resp.status().as_u16(),
                   ms = t0.elapsed().as_secs_f64() * 1e3, "request");
    if let Ok(v) = HeaderValue::from_str(&id) {
        resp.headers_mut().insert("x-request-id", v);
    }
    resp
}

async fn authorize(app: &App, need: Scope, mut req: Request, next: Next) -> Response {
    let rid = req.extensions().get::<RequestId>().cloned().unwrap_or(RequestId("req-unknown".into()));
    let token =
        req.headers().get("authorization").and_then(|v| v.to_str().ok()).and_then(|v| v.strip_prefix("Bearer "));
    let Some(token) = token else {
        return ApiError::new(StatusCode::UNAUTHORIZED, &rid, "no bearer token (Authorization: Bearer <token>)")
            .into_response();
    };
    let Some(entry) = app.tokens.verify(token.trim()) else {
        return ApiError::new(StatusCode::UNAUTHORIZED, &rid, "unknown token").into_response();
    };
    if entry.scope < need {
        let msg = format!("token {} has scope {}; this needs {need}", entry.id, entry.scope);
        return ApiError::new(StatusCode::FORBIDDEN, &rid, msg).into_response();
    }
    req.extensions_mut().insert(Principal { token_id: entry.id.clone(), scope: entry.scope });
    next.run(req).await
}

async fn need_read(State(app): State<App>, req: Request, next: Next) -> Response {
    authorize(&app, Scope::Read, req, next).await
}

async fn need_command(State(app): State<App>, req: Request, next: Next) -> Response {
    authorize(&app, Scope::Command, req, next).await
}

pub fn router(app: App) -> Router {
    let read = Router::new()
        .route("/v1/state", get(state))
        .route("/v1/state/stream", get(stream))
        .route("/v1/envelope", get(envelope))
        .route("/v1/camera", get(camera))
        .route("/v1/gripper", post(gripper))
        .route("/v1/plans/{id}", get(get_plan))
        .route_layer(middleware::from_fn_with_state(app.clone(), need_read));
    let command = Router::new()
        .route("/v1/lease", post(lease_acquire).delete(lease_release))
        .route("/v1/lease/heartbeat", post(heartbeat))
        .route("/v1/plans", post(make_plan))
        .route("/v1/plans/{id}/dry-run", post(dry_run))
        .route("/v1/plans/{id}/execute", post(execute))
        .route("/v1/stop", post(stop))
        .route("/v1/estop", post(estop))
        .route("/v1/recover", post(recover))
        .route_layer(middleware::from_fn_with_state(app.clone(), need_command));
    Router::new()
        .route("/v1/health", get(|| async { Json(json!({"ok": true})) }))
        .merge(read)
        .merge(command)
        .layer(middleware::from_fn(request_id))
        .with_state(app)
}

async fn state(State(app): State<App>, Extension(rid): Extension<RequestId>) -> ApiResult {
    let mut v = serde_json::to_value(app.shared.snapshot()).expect("state serialises");
    v["request_id"] = json!(rid.0);
    Ok(Json(v))
}

async fn stream(State(app): State<App>) -> impl IntoResponse {
    let rx = app.shared.tx.subscribe();
    let s = tokio_stream::wrappers::WatchStream::new(rx)
        .map(|st| Event::default().event("state").json_data(&st).map_err(axum::Error::new));
    Sse::new(s).keep_alive(KeepAlive::default())
}

async fn envelope(State(app): State<App>, Extension(rid): Extension<RequestId>) -> ApiResult {
    Ok(Json(json!({"envelope": app.shared.envelope, "request_id": rid.0})))
}

/// Sends a command to the robot thread and waits for its answer.
async fn ask<T>(
    app: &App,
    rid: &RequestId,
    make: impl FnOnce(oneshot::Sender<Result<T, BackendError>>) -> Command,
) -> Result<T, ApiError> {
    let (tx, rx) = oneshot::channel();
    app.robot
        .send(make(tx))
        .map_err(|_| ApiError::new(StatusCode::SERVICE_UNAVAILABLE, rid, "the robot thread has ended"))?;
    rx.await
        .map_err(|_| ApiError::new(StatusCode::SERVICE_UNAVAILABLE, rid, "the robot thread dropped the command"))?
        .map_err(|e| backend_error(rid, e))
}

fn refuse_while_executing(app: &App, rid: &RequestId) -> Result<(), ApiError> {
    let s = app.shared.state.lock().expect("state lock");
    if matches!(s.mode, Mode::Executing | Mode::Planning) {
        return Err(ApiError::new(StatusCode::CONFLICT, rid, format!("the robot is busy: {}", s.mode_text)));
    }
    Ok(())
}

async fn camera(State(app): State<App>, Extension(rid): Extension<RequestId>) -> ApiResult {
    refuse_while_executing(&app, &rid)?;
    let cam = ask(&app, &rid, |reply| Command::Camera { reply }).await?;
    Ok(Json(json!({
        "request_id": rid.0,
        "width": cam.width, "height": cam.height,
        "intrinsics": {"fx": cam.intrinsics[0], "fy": cam.intrinsics[1], "cx": cam.intrinsics[2], "cy": cam.intrinsics[3]},
        "world_from_camera": cam.world_from_camera,
        "png_base64": base64::engine::general_purpose::STANDARD.encode(&cam.png),
        "depth_png_base64": base64::engine::general_purpose::STANDARD.encode(&cam.depth_png),
        "mask_png_base64": cam.mask_png.as_ref().map(|m| base64::engine::general_purpose::STANDARD.encode(m)),
    })))
}

/// The caller must hold the lease (header `X-Raap-Lease`).
fn require_lease(app: &App, rid: &RequestId, who: &Principal, headers: &HeaderMap) -> Result<(), ApiError> {
    let given = headers.get("x-raap-lease").and_then(|v| v.to_str().ok());
    let lease = app.shared.lease.lock().expect("lease lock");
    match lease.as_ref() {
        None => Err(ApiError::new(StatusCode::CONFLICT, rid, "no command lease: POST /v1/lease first")),
        Some(l) if Some(l.id.as_str()) != given || l.token_id != who.token_id => {
            let mut e =
                ApiError::new(StatusCode::CONFLICT, rid, format!("the command lease is held by {}", l.holder()));
            e.extra = Some(json!({"holder": l.client, "token_id": l.token_id}));
            Err(e)
        }
        Some(_) => Ok(()),
    }
}

async fn lease_acquire(
    State(app): State<App>,
    Extension(rid): Extension<RequestId>,
    Extension(who): Extension<Principal>,
    body: axum::body::Bytes,
) -> ApiResult {
    // The body is optional: `{"client": NAME}` names the holder others are told about.
    let body: Option<Value> = serde_json::from_slice(&body).ok();
    let client = body
        .as_ref()
        .and_then(|b| b.get("client"))
        .and_then(Value::as_str)
        .unwrap_or("anonymous")
        .chars()
        .take(64)
        .collect::<String>();
    let now = Instant::now();
    let view = {
        let mut lease = app.shared.lease.lock().expect("lease lock");
        if let Some(l) = lease.as_ref()
            && !l.expired(now)
            && (l.token_id != who.token_id || l.client != client)
        {
            let mut e =
                ApiError::new(StatusCode::CONFLICT, &rid, format!("the command lease is held by {}", l.holder()));
            e.extra = Some(json!({"holder": l.client, "token_id": l.token_id}));
            return Err(e);
        }
        let l = Lease {
            id: app.shared.next_id("lease"),
            client: client.clone(),
            token_id: who.token_id.clone(),
            period: app.shared.lease_period,
            last_beat: now,
        };
        let id = l.id.clone();
        let view = l.view(now);
        *lease = Some(l);
        (id, view)
    };
    tracing::info!(request_id = %rid.0, %client, token = %who.token_id, lease = %view.0, "lease acquired");
    app.shared.update(|_| {});
    Ok(Json(json!({"lease_id": view.0, "lease": view.1, "request_id": rid.0})))
}

async fn heartbeat(
    State(app): State<App>,
    Extension(rid): Extension<RequestId>,
    Extension(who): Extension<Principal>,
    headers: HeaderMap,
) -> ApiResult {
    require_lease(&app, &rid, &who, &headers)?;
    let mut lease = app.shared.lease.lock().expect("lease lock");
    let l = lease.as_mut().expect("checked above");
    l.last_beat = Instant::now();
    Ok(Json(json!({"lease": l.view(l.last_beat), "request_id": rid.0})))
}

async fn lease_release(
    State(app): State<App>,
    Extension(rid): Extension<RequestId>,
    Extension(who): Extension<Principal>,
    headers: HeaderMap,
) -> ApiResult {
    require_lease(&app, &rid, &who, &headers)?;
    *app.shared.lease.lock().expect("lease lock") = None;
    app.shared.update(|_| {});
    Ok(Json(json!({"released": true, "request_id": rid.0})))
}

/// A request body as `T`, or 400 naming `what` and serde's reason.
fn parse_body<T: serde::de::DeserializeOwned>(rid: &RequestId, body: Value, what: &str) -> Result<T, ApiError> {
    serde_json::from_value(body).map_err(|e| ApiError::new(StatusCode::BAD_REQUEST, rid, format!("{what}: {e}")))
}

async fn make_plan(
    State(app): State<App>,
    Extension(rid): Extension<RequestId>,
    Extension(who): Extension<Principal>,
    headers: HeaderMap,
    Json(body): Json<Value>,
) -> ApiResult {
    require_lease(&app, &rid, &who, &headers)?;
    let req: PlanRequest = parse_body(&rid, body, "plan request")?;
    refuse_while_executing(&app, &rid)?;
    let (req, query) = match req {
        PlanRequest::Rgbd { .. } => {
            let (req, summary) = perceive(&app, &rid, req).await?;
            (req, Some(summary))
        }
        req => (req, None),
    };
    let id = app.shared.next_id("plan");
    let (i, r) = (id.clone(), rid.0.clone());
    let plan = ask(&app, &rid, move |reply| Command::Plan { id: i, request_id: r, req: Box::new(req), reply })
        .await
        .map_err(|mut e| {
            // What the engine answered, for the operator who asks why no plan came of it.
            e.extra = query.clone().map(|q| json!({"query": q}));
            e
        })?;
    tracing::info!(request_id = %rid.0, plan = %id, waypoints = plan.waypoints.len(), "planned");
    let v = json!({"plan": &plan, "query": query, "request_id": rid.0});
    let mut plans = app.shared.plans.lock().expect("plans lock");
    plans.insert(id, plan);
    crate::plan::keep_recent(&mut plans);
    drop(plans);
    Ok(Json(v))
}

/// An `rgbd` request through the query engine (off the async threads: a query is ~1 s of model work), as the
/// `affordance_3d` request the backend plans, and what the engine found.
async fn perceive(app: &App, rid: &RequestId, req: PlanRequest) -> Result<(PlanRequest, Value), ApiError> {
    let Some(p) = app.perception.clone() else {
        return Err(ApiError::new(
            StatusCode::UNPROCESSABLE_ENTITY,
            rid,
            "rgbd plans need a memory: start the daemon with --memory DIR".to_string(),
        ));
    };
    let PlanRequest::Rgbd {
        task,
        rgb_png_base64,
        depth_png_base64,
        mask_png_base64,
        intrinsics,
        world_from_camera,
        k,
        motion_m,
    } = req
    else {
        unreachable!("called for rgbd requests");
    };
    let t = task.clone();
    let found = tokio::task::spawn_blocking(move || {
        p.perceive(&crate::perceive::RgbdInput {
            task: &t,
            rgb_png_base64: &rgb_png_base64,
            depth_png_base64: &depth_png_base64,
            mask_png_base64: mask_png_base64.as_deref(),
            intrinsics,
            world_from_camera,
            k,
        })
    })
    .await
    .map_err(|e| ApiError::new(StatusCode::INTERNAL_SERVER_ERROR, rid, format!("query: {e}")))?;
    let found = found.map_err(|e| {
        let status = match e {
            crate::perceive::PerceiveError::Input { .. } => StatusCode::BAD_REQUEST,
            _ => StatusCode::UNPROCESSABLE_ENTITY,
        };
        ApiError::new(status, rid, format!("rgbd plan: {e}"))
    })?;
    tracing::info!(request_id = %rid.0, contact = ?found.contact_world_m, direction = ?found.direction_world, "rgbd: the query engine answered");
    let req = PlanRequest::Affordance3d {
        task,
        contact_world_m: found.contact_world_m,
        direction_world: found.direction_world,
        motion_m,
    };
    Ok((req, found.summary))
}

/// A hand command (homing, move, grasp, stop) from the lease holder, while the arm is idle.
async fn gripper(
    State(app): State<App>,
    Extension(rid): Extension<RequestId>,
    Extension(who): Extension<Principal>,
    headers: HeaderMap,
    Json(body): Json<Value>,
) -> ApiResult {
    require_lease(&app, &rid, &who, &headers)?;
    let cmd: crate::backend::gripper::GripperCommand = parse_body(&rid, body, "gripper command")?;
    cmd.check().map_err(|e| ApiError::new(StatusCode::BAD_REQUEST, &rid, format!("gripper command: {e}")))?;
    refuse_while_executing(&app, &rid)?;
    let view = ask(&app, &rid, move |reply| Command::Gripper { cmd, reply }).await?;
    Ok(Json(json!({"gripper": view, "request_id": rid.0})))
}

fn no_plan(rid: &RequestId, id: &str) -> ApiError {
    ApiError::new(StatusCode::NOT_FOUND, rid, format!("no plan {id}"))
}

async fn get_plan(State(app): State<App>, Extension(rid): Extension<RequestId>, Path(id): Path<String>) -> ApiResult {
    let plans = app.shared.plans.lock().expect("plans lock");
    let p = plans.get(&id).ok_or_else(|| no_plan(&rid, &id))?;
    Ok(Json(json!({"plan": p, "request_id": rid.0})))
}

async fn dry_run(
    State(app): State<App>,
    Extension(rid): Extension<RequestId>,
    Extension(who): Extension<Principal>,
    headers: HeaderMap,
    Path(id): Path<String>,
) -> ApiResult {
    require_lease(&app, &rid, &who, &headers)?;
    let mut plans = app.shared.plans.lock().expect("plans lock");
    let p = plans.get_mut(&id).ok_or_else(|| no_plan(&rid, &id))?;
    let d = p.dry_run(&app.shared.envelope);
    tracing::info!(request_id = %rid.0, plan = %id, passed = d.passed, violations = d.violations.len(), "dry run");
    p.dry_run = Some(d.clone());
    Ok(Json(json!({"plan_id": id, "passed": d.passed, "checked": d.checked, "violations": d.violations,
                   "request_id": rid.0})))
}

async fn execute(
    State(app): State<App>,
    Extension(rid): Extension<RequestId>,
    Extension(who): Extension<Principal>,
    headers: HeaderMap,
    Path(id): Path<String>,
) -> Result<(StatusCode, Json<Value>), ApiError> {
    require_lease(&app, &rid, &who, &headers)?;
    let plan = app.shared.plans.lock().expect("plans lock").get(&id).cloned();
    let plan = plan.ok_or_else(|| no_plan(&rid, &id))?;
    match &plan.dry_run {
        None => {
            return Err(ApiError::new(StatusCode::CONFLICT, &rid, format!("plan {id} has not been dry-run")));
        }
        Some(d) if !d.passed => {
            let mut e = ApiError::new(
                StatusCode::CONFLICT,
                &rid,
                format!("plan {id} failed its dry run ({} violations): not executed", d.violations.len()),
            );
            e.extra = Some(json!({"violations": d.violations}));
            return Err(e);
        }
        Some(_) => {}
    }
    refuse_while_executing(&app, &rid)?;
    let r = rid.0.clone();
    let mcap = ask(&app, &rid, move |reply| Command::Execute { plan: Box::new(plan), request_id: r, reply }).await?;
    Ok((
        StatusCode::ACCEPTED,
        Json(json!({"plan_id": id, "started": true, "mcap": mcap.display().to_string(), "request_id": rid.0})),
    ))
}

async fn stop(
    State(app): State<App>,
    Extension(rid): Extension<RequestId>,
    Extension(who): Extension<Principal>,
) -> ApiResult {
    // Anyone with a command token may stop the arm, lease or not.
    app.shared.request_stop(&format!("stop by token {} ({})", who.token_id, rid.0), false);
    Ok(Json(json!({"stopping": true, "request_id": rid.0})))
}

async fn estop(
    State(app): State<App>,
    Extension(rid): Extension<RequestId>,
    Extension(who): Extension<Principal>,
) -> ApiResult {
    app.shared.request_stop(&format!("estop by token {} ({})", who.token_id, rid.0), true);
    let executing = app.shared.state.lock().expect("state lock").mode == Mode::Executing;
    if !executing {
        app.shared.update(|s| {
            s.mode = Mode::Estopped;
            s.mode_text = format!("estopped: by token {}", who.token_id);
        });
    }
    tracing::warn!(request_id = %rid.0, token = %who.token_id, "estop");
    Ok(Json(json!({"estopped": true, "request_id": rid.0})))
}

async fn recover(
    State(app): State<App>,
    Extension(rid): Extension<RequestId>,
    Extension(who): Extension<Principal>,
    headers: HeaderMap,
) -> ApiResult {
    require_lease(&app, &rid, &who, &headers)?;
    refuse_while_executing(&app, &rid)?;
    let r = rid.0.clone();
    ask(&app, &rid, move |reply| Command::Recover { request_id: r, reply }).await?;
    Ok(Json(json!({"mode": "idle", "request_id": rid.0})))
}
