//! The HTTP layer: routes, extracting who is asking, and turning the pure decisions of
//! [`crate::api`], [`crate::auth`] and [`crate::pages`] into responses. Nothing is decided
//! here that is not decided by a function tested on its own.

use std::net::SocketAddr;
use std::sync::{Arc, Mutex};
use std::time::Instant;

use axum::body::Bytes;
use axum::extract::rejection::{FormRejection, QueryRejection};
use axum::extract::{ConnectInfo, DefaultBodyLimit, Path, Query, State};
use axum::http::{header, HeaderMap, HeaderValue, StatusCode};
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{Html, IntoResponse, Redirect, Response};
use axum::routing::{get, post};
use axum::{Form, Router};
use base64::Engine as _;
use futures_util::stream::{self, Stream, StreamExt};
use maud::Markup;
use serde::Deserialize;
use serde_json::{json, Value};
use tokio::sync::broadcast::error::RecvError;
use umr_msgs::{CameraRequest, CancelRequest, QuoteReply, Teleop, Validate};

use crate::api::{
    self, booking_result, booking_view, parse_body, quote_view, ApiError, BookingBody, LoginBody,
};
use crate::auth::{
    self, LoginLimiter, Presented, Session, Sessions, CSRF_HEADER, LOGIN_CSRF_COOKIE,
    SESSION_COOKIE,
};
use crate::backend::{Backend, BookingRecord, LiveEvent, User};
use crate::pages::{self, BookForm, PageCtx};

/// Settings of the web server.
#[derive(Debug, Clone, Default)]
pub struct WebConfig {
    /// Each robot's onboard touch-screen page (robot id → URL), linked from the monitor.
    pub onboard_urls: std::collections::BTreeMap<String, String>,
    /// The building's time zone, for "HH:MM" and every time shown.
    pub zone: crate::timefmt::Zone,
    /// Mark cookies `Secure` (set when the site is served over HTTPS).
    pub secure_cookies: bool,
}

/// The web server's state: the backend, the sessions and the login limiter.
pub struct App<B> {
    pub backend: Arc<B>,
    sessions: Mutex<Sessions>,
    limiter: Mutex<LoginLimiter>,
    config: WebConfig,
}

impl<B: Backend> App<B> {
    pub fn new(backend: Arc<B>, config: WebConfig) -> Arc<Self> {
        Arc::new(App {
            backend,
            sessions: Mutex::new(Sessions::new()),
            limiter: Mutex::new(LoginLimiter::new()),
            config,
        })
    }

    fn sessions(&self) -> std::sync::MutexGuard<'_, Sessions> {
        self.sessions.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn limiter(&self) -> std::sync::MutexGuard<'_, LoginLimiter> {
        self.limiter.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn cookie(&self, name: &str, value: &str, path: &str, max_age_s: Option<u64>) -> HeaderValue {
        let mut c = format!("{name}={value}; Path={path}; HttpOnly; SameSite=Strict");
        if let Some(s) = max_age_s {
            c.push_str(&format!("; Max-Age={s}"));
        }
        if self.config.secure_cookies {
            c.push_str("; Secure");
        }
        HeaderValue::from_str(&c).expect("cookie values are hex tokens")
    }

    /// The session of a request, and how its token came.
    fn caller(&self, headers: &HeaderMap) -> Result<(Session, Presented), ApiError> {
        let h = |n: header::HeaderName| headers.get(n).and_then(|v| v.to_str().ok());
        let presented = auth::presented(h(header::AUTHORIZATION), h(header::COOKIE));
        let token = match &presented {
            Presented::Bearer(t) | Presented::Cookie(t) => t.clone(),
            Presented::None => {
                return Err(ApiError::unauthorized(
                    "log in first: POST /api/login, then send Authorization: Bearer TOKEN",
                ))
            }
        };
        match self.sessions().get(&token, Instant::now()) {
            Some(s) => Ok((s, presented)),
            None => Err(ApiError::unauthorized(
                "the session is unknown or has expired; log in again",
            )),
        }
    }

    /// The caller of a state-changing request: cookie sessions must carry the CSRF token
    /// (`X-CSRF-Token` header, or `form_csrf` from a form).
    fn changer(&self, headers: &HeaderMap, form_csrf: Option<&str>) -> Result<Session, ApiError> {
        let (s, presented) = self.caller(headers)?;
        let sent = headers
            .get(CSRF_HEADER)
            .and_then(|v| v.to_str().ok())
            .or(form_csrf);
        auth::check_csrf(&presented, &s, sent)?;
        Ok(s)
    }
}

type AppState<B> = State<Arc<App<B>>>;

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        let status = StatusCode::from_u16(self.status).unwrap_or(StatusCode::INTERNAL_SERVER_ERROR);
        let mut r = (status, axum::Json(self.body())).into_response();
        if self.status == 401 {
            r.headers_mut()
                .insert(header::WWW_AUTHENTICATE, HeaderValue::from_static("Bearer"));
        }
        r
    }
}

type ApiResult = Result<Response, ApiError>;

fn json(status: StatusCode, v: Value) -> Response {
    (status, axum::Json(v)).into_response()
}

/// Every route of the site and the API.
pub fn router<B: Backend>(app: Arc<App<B>>) -> Router {
    Router::new()
        // API
        .route("/api/login", post(api_login::<B>))
        .route("/api/logout", post(api_logout::<B>))
        .route("/api/me", get(api_me::<B>))
        .route("/api/locations", get(api_locations::<B>))
        .route("/api/floors", get(api_floors::<B>))
        .route("/api/quote", post(api_quote::<B>))
        .route("/api/bookings", get(api_bookings::<B>).post(api_book::<B>))
        .route(
            "/api/bookings/{id}",
            get(api_booking::<B>).delete(api_cancel::<B>),
        )
        .route("/api/robots", get(api_robots::<B>))
        .route("/api/robots/{id}/teleop", post(api_teleop::<B>))
        .route("/api/robots/{id}/camera", get(api_camera::<B>))
        .route("/api/robots/{id}/obstacles", get(api_obstacles::<B>))
        .route("/api/events", get(api_events::<B>))
        .route("/maps/{file}", get(map_svg::<B>))
        // pages
        .route("/", get(|| async { Redirect::to("/book") }))
        .route("/login", get(login_page::<B>).post(login_form::<B>))
        .route("/logout", post(logout_form::<B>))
        .route("/book", get(book_page::<B>))
        .route("/book/quote", post(book_quote::<B>))
        .route("/book/edit", post(book_edit::<B>))
        .route("/book/confirm", post(book_confirm::<B>))
        .route("/bookings", get(bookings_page::<B>))
        .route("/bookings/{id}/cancel", post(cancel_form::<B>))
        .route("/monitor", get(monitor_page::<B>))
        .route("/telepresence", get(telepresence_index::<B>))
        .route("/telepresence/{robot}", get(telepresence_page::<B>))
        .route("/admin", get(admin_page::<B>))
        .route("/static/{file}", get(static_file))
        .fallback(|| async { ApiError::not_found("no such page or endpoint") })
        .layer(DefaultBodyLimit::max(api::MAX_BODY_BYTES * 4))
        .layer(axum::middleware::map_response(security_headers))
        .with_state(app)
}

/// Scripts only from our own files (no inline script can run, whatever got into a page);
/// inline styles are allowed because the map's SVG carries its own `<style>`.
async fn security_headers(mut r: Response) -> Response {
    let h = r.headers_mut();
    h.insert(
        header::CONTENT_SECURITY_POLICY,
        HeaderValue::from_static(
            "default-src 'self'; img-src 'self' data:; script-src 'self'; \
             style-src 'self' 'unsafe-inline'; object-src 'none'; base-uri 'none'; \
             frame-ancestors 'none'; form-action 'self'",
        ),
    );
    h.insert(
        header::X_CONTENT_TYPE_OPTIONS,
        HeaderValue::from_static("nosniff"),
    );
    h.insert(header::X_FRAME_OPTIONS, HeaderValue::from_static("DENY"));
    h.insert(
        header::REFERRER_POLICY,
        HeaderValue::from_static("same-origin"),
    );
    r
}

/// Serves the site on `listener` until `shutdown` resolves.
pub async fn serve<B: Backend>(
    listener: tokio::net::TcpListener,
    app: Arc<App<B>>,
    shutdown: impl std::future::Future<Output = ()> + Send + 'static,
) -> std::io::Result<()> {
    axum::serve(
        listener,
        router(app).into_make_service_with_connect_info::<SocketAddr>(),
    )
    .with_graceful_shutdown(shutdown)
    .await
}

// ---------------------------------------------------------------- login

enum LoginOutcome {
    Ok(User, String),
    Refused(ApiError),
}

async fn do_login<B: Backend>(
    app: &App<B>,
    ip: std::net::IpAddr,
    username: &str,
    password: &str,
) -> LoginOutcome {
    if let Err(e) = api::check_username(username).and_then(|_| api::check_password(password)) {
        return LoginOutcome::Refused(e);
    }
    if let Err(wait) = app.limiter().check(username, ip, Instant::now()) {
        let mut e = ApiError::too_many(format!(
            "too many failed logins for {username}; try again in {} s",
            wait.as_secs().max(1)
        ));
        e.extra = Some(json!({"retry_after_s": wait.as_secs().max(1)}));
        return LoginOutcome::Refused(e);
    }
    match app.backend.authenticate(username, password).await {
        Ok(Some(user)) => {
            app.limiter().succeeded(username, ip);
            let token = app.sessions().open(user.clone(), Instant::now());
            tracing::info!(user = %user.name, "logged in");
            LoginOutcome::Ok(user, token)
        }
        Ok(None) => {
            app.limiter().failed(username, ip, Instant::now());
            tracing::info!(user = %username, %ip, "failed login");
            LoginOutcome::Refused(ApiError::unauthorized(
                "the user name or the password is wrong",
            ))
        }
        Err(e) => LoginOutcome::Refused(e.into()),
    }
}

async fn api_login<B: Backend>(
    State(app): AppState<B>,
    ConnectInfo(addr): ConnectInfo<SocketAddr>,
    body: Bytes,
) -> ApiResult {
    let b: LoginBody = parse_body(&body)?;
    match do_login(&app, addr.ip(), &b.username, &b.password).await {
        LoginOutcome::Ok(user, token) => Ok(json(
            StatusCode::OK,
            json!({"token": token, "user": user.name, "admin": user.admin}),
        )),
        LoginOutcome::Refused(e) => Err(e),
    }
}

async fn api_logout<B: Backend>(State(app): AppState<B>, headers: HeaderMap) -> ApiResult {
    app.changer(&headers, None)?;
    if let Presented::Bearer(t) | Presented::Cookie(t) = session_token(&headers) {
        app.sessions().close(&t);
    }
    Ok(json(StatusCode::OK, json!({"logged_out": true})))
}

fn session_token(headers: &HeaderMap) -> Presented {
    let h = |n: header::HeaderName| headers.get(n).and_then(|v| v.to_str().ok());
    auth::presented(h(header::AUTHORIZATION), h(header::COOKIE))
}

async fn api_me<B: Backend>(State(app): AppState<B>, headers: HeaderMap) -> ApiResult {
    let (s, _) = app.caller(&headers)?;
    Ok(json(
        StatusCode::OK,
        json!({"user": s.user.name, "admin": s.user.admin, "csrf": s.csrf}),
    ))
}

// ---------------------------------------------------------------- places, bookings

async fn api_locations<B: Backend>(State(app): AppState<B>, headers: HeaderMap) -> ApiResult {
    app.caller(&headers)?;
    Ok(json(
        StatusCode::OK,
        json!({"locations": app.backend.locations()}),
    ))
}

async fn api_floors<B: Backend>(State(app): AppState<B>, headers: HeaderMap) -> ApiResult {
    app.caller(&headers)?;
    let floors: Vec<Value> = app
        .backend
        .floors()
        .iter()
        .map(|f| json!({"level": f.level, "name": f.name, "bounds": f.bounds, "svg": format!("/maps/{}.svg", f.level)}))
        .collect();
    Ok(json(StatusCode::OK, json!({"floors": floors})))
}

async fn map_svg<B: Backend>(
    State(app): AppState<B>,
    headers: HeaderMap,
    Path(file): Path<String>,
) -> ApiResult {
    app.caller(&headers)?;
    let level: i32 = file
        .strip_suffix(".svg")
        .and_then(|l| l.parse().ok())
        .ok_or_else(|| ApiError::not_found("maps are at /maps/LEVEL.svg"))?;
    let f = app
        .backend
        .floors()
        .into_iter()
        .find(|f| f.level == level)
        .ok_or_else(|| ApiError::not_found(format!("there is no floor {level}")))?;
    let [x, y, w, h] = f.bounds;
    let svg = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" viewBox=\"{x} {y} {w} {h}\">{}</svg>",
        f.svg_body
    );
    Ok(([(header::CONTENT_TYPE, "image/svg+xml")], svg).into_response())
}

/// Validates a booking body and turns it into the scheduler's request.
fn booking_request<B: Backend>(
    app: &App<B>,
    user: &User,
    body: &BookingBody,
) -> Result<umr_msgs::BookingRequest, ApiError> {
    body.to_request(
        user,
        app.backend.now(),
        app.config.zone,
        &app.backend.locations(),
    )
}

async fn api_quote<B: Backend>(
    State(app): AppState<B>,
    headers: HeaderMap,
    body: Bytes,
) -> ApiResult {
    let s = app.changer(&headers, None)?;
    let req = booking_request(&app, &s.user, &parse_body(&body)?)?;
    let reply = app.backend.quote(req).await?;
    Ok(json(
        StatusCode::OK,
        serde_json::to_value(quote_view(reply)?).unwrap_or_default(),
    ))
}

async fn api_book<B: Backend>(
    State(app): AppState<B>,
    headers: HeaderMap,
    body: Bytes,
) -> ApiResult {
    let s = app.changer(&headers, None)?;
    let req = booking_request(&app, &s.user, &parse_body(&body)?)?;
    let reply = booking_result(app.backend.book(req).await?)?;
    tracing::info!(user = %s.user.name, ?reply, "booked");
    Ok(json(
        StatusCode::CREATED,
        serde_json::to_value(reply).unwrap_or_default(),
    ))
}

#[derive(Deserialize)]
struct ListQuery {
    #[serde(default)]
    all: bool,
}

async fn api_bookings<B: Backend>(
    State(app): AppState<B>,
    headers: HeaderMap,
    q: Result<Query<ListQuery>, QueryRejection>,
) -> ApiResult {
    let (s, _) = app.caller(&headers)?;
    let Query(q) = q.map_err(|e| ApiError::bad_request(format!("query: {}", e.body_text())))?;
    if q.all && !s.user.admin {
        return Err(ApiError::forbidden(
            "only an admin may list everyone's bookings",
        ));
    }
    let list = app
        .backend
        .bookings((!q.all).then_some(s.user.name.as_str()))
        .await?;
    let views: Vec<_> = list
        .iter()
        .filter(|b| auth::may_see(&s.user, b))
        .map(booking_view)
        .collect();
    Ok(json(StatusCode::OK, json!({"bookings": views})))
}

fn parse_id(id: &str) -> Result<u64, ApiError> {
    id.parse().map_err(|_| {
        ApiError::bad_request(format!(
            "booking id must be a number, got {:?}",
            id.chars().take(30).collect::<String>()
        ))
    })
}

async fn visible_booking<B: Backend>(
    app: &App<B>,
    user: &User,
    id: &str,
) -> Result<BookingRecord, ApiError> {
    let id = parse_id(id)?;
    let b = app
        .backend
        .booking(id)
        .await?
        .ok_or_else(|| ApiError::not_found(format!("there is no booking {id}")))?;
    if !auth::may_see(user, &b) {
        return Err(ApiError::forbidden(format!(
            "booking {id} is someone else's"
        )));
    }
    Ok(b)
}

async fn api_booking<B: Backend>(
    State(app): AppState<B>,
    headers: HeaderMap,
    Path(id): Path<String>,
) -> ApiResult {
    let (s, _) = app.caller(&headers)?;
    let b = visible_booking(&app, &s.user, &id).await?;
    Ok(json(
        StatusCode::OK,
        serde_json::to_value(booking_view(&b)).unwrap_or_default(),
    ))
}

async fn cancel<B: Backend>(
    app: &App<B>,
    user: &User,
    id: &str,
) -> Result<BookingRecord, ApiError> {
    let id = parse_id(id)?;
    let b = app
        .backend
        .booking(id)
        .await?
        .ok_or_else(|| ApiError::not_found(format!("there is no booking {id}")))?;
    auth::may_cancel(user, &b)?;
    app.backend
        .cancel(CancelRequest {
            booking_id: id,
            user: user.name.clone(),
            admin: user.admin,
        })
        .await?;
    tracing::info!(user = %user.name, booking = id, "cancelled");
    Ok(app.backend.booking(id).await?.unwrap_or(b))
}

async fn api_cancel<B: Backend>(
    State(app): AppState<B>,
    headers: HeaderMap,
    Path(id): Path<String>,
) -> ApiResult {
    let s = app.changer(&headers, None)?;
    let b = cancel(&app, &s.user, &id).await?;
    Ok(json(
        StatusCode::OK,
        json!({"cancelled": b.id, "booking": booking_view(&b)}),
    ))
}

// ---------------------------------------------------------------- robots

async fn api_robots<B: Backend>(State(app): AppState<B>, headers: HeaderMap) -> ApiResult {
    app.caller(&headers)?;
    Ok(json(
        StatusCode::OK,
        json!({"robots": app.backend.robots()}),
    ))
}

async fn api_obstacles<B: Backend>(
    State(app): AppState<B>,
    headers: HeaderMap,
    Path(robot): Path<String>,
) -> ApiResult {
    app.caller(&headers)?;
    if !app.backend.robots().iter().any(|r| r.state.robot == robot) {
        return Err(ApiError::not_found("there is no such robot"));
    }
    let o = app.backend.obstacles(&robot);
    Ok(json(
        StatusCode::OK,
        serde_json::to_value(o).unwrap_or_default(),
    ))
}

/// Checks that `user` drives `robot` now (404 for an unknown robot, 403 otherwise).
async fn driver_check<B: Backend>(app: &App<B>, user: &User, robot: &str) -> Result<(), ApiError> {
    let view = app
        .backend
        .robots()
        .into_iter()
        .find(|r| r.state.robot == robot)
        .ok_or_else(|| {
            ApiError::not_found(format!(
                "there is no robot {:?}",
                robot.chars().take(64).collect::<String>()
            ))
        })?;
    let booking = match view.state.booking_id {
        Some(id) => app.backend.booking(id).await?,
        None => None,
    };
    auth::may_drive(user, &view.state, booking.as_ref())
}

async fn api_teleop<B: Backend>(
    State(app): AppState<B>,
    headers: HeaderMap,
    Path(robot): Path<String>,
    body: Bytes,
) -> ApiResult {
    let s = app.changer(&headers, None)?;
    let cmd: Teleop = parse_body(&body)?;
    api::check_teleop(&cmd, &app.backend.floors())?;
    driver_check(&app, &s.user, &robot).await?;
    app.backend.teleop(&robot, &s.user.name, cmd).await?;
    Ok(json(StatusCode::ACCEPTED, json!({"sent": true})))
}

async fn api_camera<B: Backend>(
    State(app): AppState<B>,
    headers: HeaderMap,
    Path(robot): Path<String>,
    q: Result<Query<CameraRequest>, QueryRejection>,
) -> ApiResult {
    let (s, _) = app.caller(&headers)?;
    let Query(req) = q.map_err(|e| ApiError::bad_request(format!("query: {}", e.body_text())))?;
    req.validate().map_err(ApiError::bad_request)?;
    driver_check(&app, &s.user, &robot).await?;
    let img = app.backend.camera(&robot, req).await?;
    let bytes = base64::engine::general_purpose::STANDARD
        .decode(img.data_base64.as_bytes())
        .map_err(|e| ApiError::internal(format!("the camera image is not base64: {e}")))?;
    let ctype = match img.format.as_str() {
        "jpeg" => "image/jpeg",
        _ => "image/png",
    };
    Ok((
        [
            (header::CONTENT_TYPE, ctype),
            (header::CACHE_CONTROL, "no-store"),
        ],
        bytes,
    )
        .into_response())
}

/// One live event as an SSE event, or `None` when this user may not see it.
fn sse_event(user: &User, ev: LiveEvent) -> Option<Event> {
    match ev {
        LiveEvent::Robot(v) => Event::default().event("robot").json_data(&*v).ok(),
        LiveEvent::Booking(b) => auth::may_see(user, &b)
            .then(|| {
                Event::default()
                    .event("booking")
                    .json_data(booking_view(&b))
                    .ok()
            })
            .flatten(),
    }
}

async fn api_events<B: Backend>(
    State(app): AppState<B>,
    headers: HeaderMap,
) -> Result<Sse<impl Stream<Item = Result<Event, std::convert::Infallible>>>, ApiError> {
    let (s, presented) = app.caller(&headers)?;
    let token = match presented {
        Presented::Bearer(t) | Presented::Cookie(t) => t,
        Presented::None => String::new(),
    };
    let user = s.user;
    // Subscribe before the snapshot, so nothing between the two is missed.
    let rx = app.backend.events();
    let snapshot: Vec<_> = app
        .backend
        .robots()
        .into_iter()
        .filter_map(|v| sse_event(&user, LiveEvent::Robot(Box::new(v))))
        .map(Ok)
        .collect();
    // The stream ends at the first event after its session was closed (logout, expiry).
    let live = stream::unfold(
        (rx, user, app, token),
        |(mut rx, user, app, token)| async move {
            loop {
                let e = match rx.recv().await {
                    Ok(ev) => match sse_event(&user, ev) {
                        Some(e) => e,
                        None => continue,
                    },
                    Err(RecvError::Lagged(n)) => {
                        Event::default().event("lagged").data(n.to_string())
                    }
                    Err(RecvError::Closed) => return None,
                };
                if !app.sessions().is_open(&token, Instant::now()) {
                    return None;
                }
                return Some((Ok(e), (rx, user, app, token)));
            }
        },
    );
    Ok(Sse::new(stream::iter(snapshot).chain(live)).keep_alive(KeepAlive::default()))
}

// ---------------------------------------------------------------- pages

fn page(status: StatusCode, m: Markup) -> Response {
    (status, Html(m.into_string())).into_response()
}

/// The cookie session of a page request, or a redirect to the login page.
fn page_session<B: Backend>(app: &App<B>, headers: &HeaderMap) -> Result<Session, Response> {
    match app.caller(headers) {
        Ok((s, Presented::Cookie(_))) => Ok(s),
        _ => Err(Redirect::to("/login").into_response()),
    }
}

fn error_response(s: Option<&Session>, e: ApiError) -> Response {
    let status = StatusCode::from_u16(e.status).unwrap_or(StatusCode::INTERNAL_SERVER_ERROR);
    let ctx = s.map(|s| PageCtx {
        user: &s.user,
        csrf: &s.csrf,
        // Error pages show no times.
        zone: crate::timefmt::Zone::UTC,
    });
    page(status, pages::error_page(ctx.as_ref(), e.status, &e.detail))
}

macro_rules! ctx {
    ($app:expr, $s:expr) => {
        PageCtx {
            user: &$s.user,
            csrf: &$s.csrf,
            zone: $app.config.zone,
        }
    };
}

async fn login_page<B: Backend>(State(app): AppState<B>, headers: HeaderMap) -> Response {
    if page_session(&app, &headers).is_ok() {
        return Redirect::to("/book").into_response();
    }
    let token = auth::random_token();
    let mut r = page(StatusCode::OK, pages::login(None, &token, ""));
    r.headers_mut().insert(
        header::SET_COOKIE,
        app.cookie(LOGIN_CSRF_COOKIE, &token, "/login", Some(3600)),
    );
    r
}

#[derive(Deserialize, Default)]
#[serde(default)]
struct LoginForm {
    username: String,
    password: String,
    csrf: String,
}

async fn login_form<B: Backend>(
    State(app): AppState<B>,
    ConnectInfo(addr): ConnectInfo<SocketAddr>,
    headers: HeaderMap,
    form: Result<Form<LoginForm>, FormRejection>,
) -> Response {
    let Ok(Form(f)) = form else {
        return error_response(None, ApiError::bad_request("the login form is malformed"));
    };
    let cookie_csrf = headers
        .get(header::COOKIE)
        .and_then(|v| v.to_str().ok())
        .and_then(|c| auth::cookie(c, LOGIN_CSRF_COOKIE));
    let fresh = auth::random_token();
    let again = |status: StatusCode, msg: &str| {
        let mut r = page(status, pages::login(Some(msg), &fresh, &f.username));
        r.headers_mut().insert(
            header::SET_COOKIE,
            app.cookie(LOGIN_CSRF_COOKIE, &fresh, "/login", Some(3600)),
        );
        r
    };
    if !cookie_csrf.is_some_and(|c| !f.csrf.is_empty() && auth::same_secret(c, &f.csrf)) {
        return again(
            StatusCode::FORBIDDEN,
            "The login form expired; please try again.",
        );
    }
    match do_login(&app, addr.ip(), &f.username, &f.password).await {
        LoginOutcome::Ok(_, token) => {
            let mut r = Redirect::to("/book").into_response();
            let h = r.headers_mut();
            h.append(
                header::SET_COOKIE,
                app.cookie(SESSION_COOKIE, &token, "/", None),
            );
            h.append(
                header::SET_COOKIE,
                app.cookie(LOGIN_CSRF_COOKIE, "", "/login", Some(0)),
            );
            r
        }
        LoginOutcome::Refused(e) => again(
            StatusCode::from_u16(e.status).unwrap_or(StatusCode::UNAUTHORIZED),
            &e.detail,
        ),
    }
}

#[derive(Deserialize, Default)]
#[serde(default)]
struct CsrfForm {
    csrf: String,
}

async fn logout_form<B: Backend>(
    State(app): AppState<B>,
    headers: HeaderMap,
    form: Result<Form<CsrfForm>, FormRejection>,
) -> Response {
    let csrf = form.map(|Form(f)| f.csrf).unwrap_or_default();
    if let Err(e) = app.changer(&headers, Some(&csrf)) {
        return error_response(None, e);
    }
    if let Presented::Cookie(t) = session_token(&headers) {
        app.sessions().close(&t);
    }
    let mut r = Redirect::to("/login").into_response();
    r.headers_mut().insert(
        header::SET_COOKIE,
        app.cookie(SESSION_COOKIE, "", "/", Some(0)),
    );
    r
}

async fn book_page<B: Backend>(State(app): AppState<B>, headers: HeaderMap) -> Response {
    let s = match page_session(&app, &headers) {
        Ok(s) => s,
        Err(r) => return r,
    };
    let b = &app.backend;
    page(
        StatusCode::OK,
        pages::book(
            &ctx!(app, s),
            &b.locations(),
            b.now(),
            &BookForm::default(),
            None,
        ),
    )
}

/// A page form post: the cookie session with its CSRF token checked, and the form.
fn form_post<B: Backend>(
    app: &App<B>,
    headers: &HeaderMap,
    form: Result<Form<BookForm>, FormRejection>,
) -> Result<(Session, BookForm), Response> {
    let s = page_session(app, headers)?;
    let Ok(Form(f)) = form else {
        return Err(error_response(
            Some(&s),
            ApiError::bad_request("the booking form is malformed"),
        ));
    };
    app.changer(headers, Some(&f.csrf))
        .map_err(|e| error_response(Some(&s), e))?;
    Ok((s, f))
}

/// A booking form post turned into the scheduler's request, or the page to answer with
/// (login, CSRF refusal, or the form again with what was wrong).
fn booking_form<B: Backend>(
    app: &App<B>,
    headers: &HeaderMap,
    form: Result<Form<BookForm>, FormRejection>,
) -> Result<(Session, BookForm, umr_msgs::BookingRequest), Response> {
    let (s, f) = form_post(app, headers, form)?;
    match f.to_body().and_then(|b| booking_request(app, &s.user, &b)) {
        Ok(req) => Ok((s, f, req)),
        Err(e) => Err(book_again(app, &s, &f, &e)),
    }
}

fn book_again<B: Backend>(app: &App<B>, s: &Session, f: &BookForm, e: &ApiError) -> Response {
    let b = &app.backend;
    let status = StatusCode::from_u16(e.status).unwrap_or(StatusCode::BAD_REQUEST);
    page(
        status,
        pages::book(&ctx!(app, s), &b.locations(), b.now(), f, Some(&e.detail)),
    )
}

fn quote_page<B: Backend>(app: &App<B>, s: &Session, f: &BookForm, reply: QuoteReply) -> Response {
    let locs = app.backend.locations();
    match reply {
        QuoteReply::Fits {
            robot, start, end, ..
        } => page(
            StatusCode::OK,
            pages::confirm(&ctx!(app, s), f, &locs, &robot, start, end),
        ),
        QuoteReply::DoesNotFit {
            reason, proposals, ..
        } => page(
            StatusCode::CONFLICT,
            pages::no_fit(&ctx!(app, s), f, &locs, &reason, &proposals),
        ),
        QuoteReply::Invalid { error } => book_again(app, s, f, &ApiError::bad_request(error)),
    }
}

async fn book_quote<B: Backend>(
    State(app): AppState<B>,
    headers: HeaderMap,
    form: Result<Form<BookForm>, FormRejection>,
) -> Response {
    let (s, f, req) = match booking_form(&app, &headers, form) {
        Ok(x) => x,
        Err(r) => return r,
    };
    match app.backend.quote(req).await {
        Ok(reply) => quote_page(&app, &s, &f, reply),
        Err(e) => book_again(&app, &s, &f, &e.into()),
    }
}

async fn book_edit<B: Backend>(
    State(app): AppState<B>,
    headers: HeaderMap,
    form: Result<Form<BookForm>, FormRejection>,
) -> Response {
    match form_post(&app, &headers, form) {
        Ok((s, f)) => {
            let b = &app.backend;
            page(
                StatusCode::OK,
                pages::book(&ctx!(app, s), &b.locations(), b.now(), &f, None),
            )
        }
        Err(r) => r,
    }
}

async fn book_confirm<B: Backend>(
    State(app): AppState<B>,
    headers: HeaderMap,
    form: Result<Form<BookForm>, FormRejection>,
) -> Response {
    let (s, f, req) = match booking_form(&app, &headers, form) {
        Ok(x) => x,
        Err(r) => return r,
    };
    match app.backend.book(req).await {
        Ok(QuoteReply::Fits {
            booking_id: Some(id),
            ..
        }) => {
            tracing::info!(user = %s.user.name, booking = id, "booked");
            Redirect::to(&format!("/bookings?booked={id}")).into_response()
        }
        Ok(QuoteReply::Fits {
            booking_id: None, ..
        }) => error_response(
            Some(&s),
            ApiError::internal("the scheduler accepted the booking but gave it no id"),
        ),
        Ok(other) => quote_page(&app, &s, &f, other),
        Err(e) => book_again(&app, &s, &f, &e.into()),
    }
}

#[derive(Deserialize, Default)]
#[serde(default)]
struct BookingsQuery {
    booked: Option<u64>,
    cancelled: Option<u64>,
}

async fn bookings_page<B: Backend>(
    State(app): AppState<B>,
    headers: HeaderMap,
    q: Result<Query<BookingsQuery>, QueryRejection>,
) -> Response {
    let s = match page_session(&app, &headers) {
        Ok(s) => s,
        Err(r) => return r,
    };
    // A malformed query on a page only loses its flash message.
    let q = q.map(|Query(q)| q).unwrap_or_default();
    let list = match app.backend.bookings(Some(&s.user.name)).await {
        Ok(l) => l,
        Err(e) => return error_response(Some(&s), e.into()),
    };
    let flash = if let Some(id) = q.booked {
        list.iter().find(|b| b.id == id).and_then(|b| {
            let (robot, start, end) = (b.robot.as_deref()?, b.scheduled_start?, b.scheduled_end?);
            pages::booked_flash(
                &api::QuoteView::Fits {
                    booking_id: Some(id),
                    robot: robot.to_string(),
                    start: crate::timefmt::format_rfc3339(start),
                    end: crate::timefmt::format_rfc3339(end),
                },
                app.config.zone,
            )
        })
    } else {
        q.cancelled.map(|id| format!("Booking #{id} is cancelled."))
    };
    page(
        StatusCode::OK,
        pages::bookings(&ctx!(app, s), &list, flash.as_deref(), false),
    )
}

async fn cancel_form<B: Backend>(
    State(app): AppState<B>,
    headers: HeaderMap,
    Path(id): Path<String>,
    form: Result<Form<CsrfForm>, FormRejection>,
) -> Response {
    let s = match page_session(&app, &headers) {
        Ok(s) => s,
        Err(r) => return r,
    };
    let csrf = form.map(|Form(f)| f.csrf).unwrap_or_default();
    if let Err(e) = app.changer(&headers, Some(&csrf)) {
        return error_response(Some(&s), e);
    }
    match cancel(&app, &s.user, &id).await {
        Ok(b) => {
            let back = if s.user.admin && b.user != s.user.name {
                "/admin"
            } else {
                "/bookings"
            };
            Redirect::to(&format!("{back}?cancelled={}", b.id)).into_response()
        }
        Err(e) => error_response(Some(&s), e),
    }
}

#[derive(Deserialize, Default)]
#[serde(default)]
struct FloorQuery {
    floor: Option<i32>,
}

fn pick_floor(
    floors: &[crate::backend::FloorMap],
    want: Option<i32>,
    fallback: Option<i32>,
) -> Option<crate::backend::FloorMap> {
    want.or(fallback)
        .and_then(|l| floors.iter().find(|f| f.level == l))
        .or(floors.first())
        .cloned()
}

async fn monitor_page<B: Backend>(
    State(app): AppState<B>,
    headers: HeaderMap,
    q: Result<Query<FloorQuery>, QueryRejection>,
) -> Response {
    let s = match page_session(&app, &headers) {
        Ok(s) => s,
        Err(r) => return r,
    };
    let floors = app.backend.floors();
    let first_robot_floor = app.backend.robots().first().map(|r| r.state.floor);
    let floor = pick_floor(
        &floors,
        q.ok().and_then(|Query(q)| q.floor),
        first_robot_floor,
    );
    page(
        StatusCode::OK,
        pages::monitor(
            &ctx!(app, s),
            &floors,
            floor.as_ref(),
            &app.config.onboard_urls,
        ),
    )
}

async fn telepresence_index<B: Backend>(State(app): AppState<B>, headers: HeaderMap) -> Response {
    let s = match page_session(&app, &headers) {
        Ok(s) => s,
        Err(r) => return r,
    };
    let mut slots = Vec::new();
    for r in app.backend.robots() {
        let b = match r.state.booking_id {
            Some(id) => app.backend.booking(id).await.ok().flatten(),
            None => None,
        };
        let tele = b.filter(|b| {
            matches!(b.spec, umr_msgs::TaskSpec::Telepresence { .. })
                && b.status == umr_msgs::BookingStatus::Executing
        });
        slots.push((r.state.robot.clone(), tele));
    }
    page(
        StatusCode::OK,
        pages::telepresence_index(&ctx!(app, s), &slots),
    )
}

async fn telepresence_page<B: Backend>(
    State(app): AppState<B>,
    headers: HeaderMap,
    Path(robot): Path<String>,
    q: Result<Query<FloorQuery>, QueryRejection>,
) -> Response {
    let s = match page_session(&app, &headers) {
        Ok(s) => s,
        Err(r) => return r,
    };
    let view = app
        .backend
        .robots()
        .into_iter()
        .find(|r| r.state.robot == robot);
    let Some(view) = view else {
        return error_response(Some(&s), ApiError::not_found("there is no such robot"));
    };
    let drive = driver_check(&app, &s.user, &robot)
        .await
        .map_err(|e| e.detail);
    let floors = app.backend.floors();
    let floor = pick_floor(
        &floors,
        q.ok().and_then(|Query(q)| q.floor),
        Some(view.state.floor),
    );
    page(
        StatusCode::OK,
        pages::telepresence(&ctx!(app, s), &robot, &floors, floor.as_ref(), drive),
    )
}

async fn admin_page<B: Backend>(State(app): AppState<B>, headers: HeaderMap) -> Response {
    let s = match page_session(&app, &headers) {
        Ok(s) => s,
        Err(r) => return r,
    };
    if !s.user.admin {
        return error_response(
            Some(&s),
            ApiError::forbidden("the admin view is for admins"),
        );
    }
    match app.backend.bookings(None).await {
        Ok(all) => page(StatusCode::OK, pages::admin(&ctx!(app, s), &all)),
        Err(e) => error_response(Some(&s), e.into()),
    }
}

async fn static_file(Path(file): Path<String>) -> Response {
    let (ctype, body): (&str, &str) = match file.as_str() {
        "style.css" => ("text/css", include_str!("../static/style.css")),
        "book.js" => ("text/javascript", include_str!("../static/book.js")),
        "live.js" => ("text/javascript", include_str!("../static/live.js")),
        "telepresence.js" => ("text/javascript", include_str!("../static/telepresence.js")),
        _ => return ApiError::not_found("no such file").into_response(),
    };
    (
        [
            (header::CONTENT_TYPE, ctype),
            (header::CACHE_CONTROL, "no-cache"),
        ],
        body,
    )
        .into_response()
}
