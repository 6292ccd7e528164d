//! The server-rendered pages. Every value is written through maud, which escapes it, so no
//! field (a user name, an object, a message, a robot's progress text) can inject markup; the
//! little JavaScript lives in `static/` and writes into the page with `textContent` and
//! `setAttribute` only.

use maud::{html, Markup, DOCTYPE};
use serde::{Deserialize, Serialize};
use umr_msgs::SimTime;

use crate::api::{booking_view, ApiError, BookingBody, BookingView, QuoteView, WhenBody};
use crate::backend::{BookingRecord, FloorMap, LocationInfo, User};
use crate::timefmt::{format_day_hhmm, format_hhmm, parse_rfc3339, ten_minute_steps, Zone};

/// What every page of a signed-in user needs.
pub struct PageCtx<'a> {
    pub user: &'a User,
    pub csrf: &'a str,
    /// The building's time zone, for every time shown.
    pub zone: Zone,
}

fn layout(title: &str, ctx: Option<&PageCtx>, active: &str, content: Markup) -> Markup {
    let link = |href: &str, label: &str, key: &str| {
        html! { a href=(href) class=[(key == active).then_some("active")] { (label) } }
    };
    html! {
        (DOCTYPE)
        html lang="en" {
            head {
                meta charset="utf-8";
                meta name="viewport" content="width=device-width, initial-scale=1";
                @if let Some(c) = ctx { meta name="csrf-token" content=(c.csrf); }
                title { (title) " — UMR" }
                link rel="stylesheet" href="/static/style.css";
            }
            body {
                header {
                    span.brand { "UMR" }
                    @if let Some(c) = ctx {
                        nav {
                            (link("/book", "Book a Robot", "book"))
                            (link("/bookings", "View Bookings", "bookings"))
                            (link("/monitor", "Monitor Robots", "monitor"))
                            (link("/telepresence", "Telepresence", "telepresence"))
                            @if c.user.admin { (link("/admin", "Admin", "admin")) }
                        }
                        form.logout method="post" action="/logout" {
                            span #whoami { (c.user.name) @if c.user.admin { " (admin)" } }
                            input type="hidden" name="csrf" value=(c.csrf);
                            button type="submit" { "Log out" }
                        }
                    }
                }
                main { h1 { (title) } (content) }
            }
        }
    }
}

pub fn login(error: Option<&str>, login_csrf: &str, username: &str) -> Markup {
    layout(
        "Log in",
        None,
        "",
        html! {
            @if let Some(e) = error { p.error #login-error { (e) } }
            form #login method="post" action="/login" {
                input type="hidden" name="csrf" value=(login_csrf);
                label { "User name " input #username name="username" value=(username) autocomplete="username" required; }
                label { "Password " input #password type="password" name="password" autocomplete="current-password" required; }
                button #login-submit type="submit" { "Log in" }
            }
        },
    )
}

/// The Book a Robot form as the browser posts it (every field, empty when unused).
#[derive(Debug, Clone, Default, Deserialize, Serialize, PartialEq)]
#[serde(default)]
pub struct BookForm {
    pub kind: String,
    pub room: String,
    pub from: String,
    pub to: String,
    pub object: String,
    pub message: String,
    pub duration_min: String,
    /// "asap", "at" or "window".
    pub when_mode: String,
    pub at_time: String,
    pub window_start: String,
    pub window_end: String,
    #[serde(skip_serializing)]
    pub csrf: String,
}

impl BookForm {
    /// The API body this form stands for: only the fields of its kind, blanks dropped.
    pub fn to_body(&self) -> Result<BookingBody, ApiError> {
        let opt = |s: &str| (!s.trim().is_empty()).then(|| s.trim().to_string());
        let mut b = BookingBody {
            kind: self.kind.clone(),
            ..Default::default()
        };
        match self.kind.as_str() {
            "goto" => b.room = opt(&self.room),
            "transport" => {
                b.from = opt(&self.from);
                b.to = opt(&self.to);
                b.object = opt(&self.object);
            }
            "message" => {
                b.room = opt(&self.room);
                b.message = opt(&self.message);
            }
            "escort" => {
                b.from = opt(&self.from);
                b.to = opt(&self.to);
            }
            "telepresence" => {
                b.room = opt(&self.room);
                b.duration_min = match opt(&self.duration_min) {
                    None => None,
                    Some(d) => Some(d.parse().map_err(|_| {
                        ApiError::bad_request(format!(
                            "duration must be a whole number of minutes, got {d:?}"
                        ))
                    })?),
                };
            }
            _ => {}
        }
        b.when = match self.when_mode.as_str() {
            "asap" | "" => WhenBody {
                asap: Some(true),
                ..Default::default()
            },
            "at" => WhenBody {
                at: Some(self.at_time.trim().to_string()),
                ..Default::default()
            },
            "window" => WhenBody {
                window: Some([
                    self.window_start.trim().to_string(),
                    self.window_end.trim().to_string(),
                ]),
                ..Default::default()
            },
            other => {
                return Err(ApiError::bad_request(format!(
                    "when must be asap, at or window, got {other:?}"
                )))
            }
        };
        Ok(b)
    }

    /// The same request at another start time (a proposal the user picked).
    pub fn at(&self, t: SimTime) -> BookForm {
        BookForm {
            when_mode: "at".into(),
            at_time: crate::timefmt::format_rfc3339(t),
            ..self.clone()
        }
    }
}

fn hidden_fields(form: &BookForm, csrf: &str) -> Markup {
    let fields = [
        ("kind", &form.kind),
        ("room", &form.room),
        ("from", &form.from),
        ("to", &form.to),
        ("object", &form.object),
        ("message", &form.message),
        ("duration_min", &form.duration_min),
        ("when_mode", &form.when_mode),
        ("at_time", &form.at_time),
        ("window_start", &form.window_start),
        ("window_end", &form.window_end),
    ];
    html! {
        input type="hidden" name="csrf" value=(csrf);
        @for (name, value) in fields { input type="hidden" name=(name) value=(value); }
    }
}

const KINDS: [(&str, &str); 5] = [
    ("goto", "Go to a room"),
    ("transport", "Transport an object"),
    ("message", "Deliver a message"),
    ("escort", "Escort a visitor"),
    ("telepresence", "Telepresence"),
];

fn time_select(name: &str, id: &str, steps: &[(String, SimTime)], chosen: &str) -> Markup {
    html! {
        select name=(name) id=(id) {
            option value="" { "—" }
            @for (label, _) in steps {
                option value=(label) selected[label == chosen] { (label) }
            }
        }
    }
}

pub fn book(
    ctx: &PageCtx,
    locations: &[LocationInfo],
    now: SimTime,
    form: &BookForm,
    error: Option<&str>,
) -> Markup {
    let steps = ten_minute_steps(now, ctx.zone);
    let kind = if form.kind.is_empty() {
        "transport"
    } else {
        form.kind.as_str()
    };
    let mode = if form.when_mode.is_empty() {
        "asap"
    } else {
        form.when_mode.as_str()
    };
    layout(
        "Book a Robot",
        Some(ctx),
        "book",
        html! {
            p.clock { "Clock: " span #clock { (format_day_hhmm(now, ctx.zone)) } }
            @if let Some(e) = error { p.error #book-error { (e) } }
            datalist #places {
                @for l in locations {
                    option value=(l.name) { (l.name) " — " (l.kind) ", floor " (l.floor) }
                }
            }
            form #book method="post" action="/book/quote" {
                input type="hidden" name="csrf" value=(ctx.csrf);
                fieldset {
                    legend { "Task" }
                    select #kind name="kind" {
                        @for (k, label) in KINDS { option value=(k) selected[k == kind] { (label) } }
                    }
                }
                (task_fields(form))
                (when_fields(form, mode, &steps))
                button #quote type="submit" { "Check availability" }
            }
            script src="/static/book.js" {}
        },
    )
}

/// The booking form's places and details (each shown for the kinds that take it).
fn task_fields(form: &BookForm) -> Markup {
    let place = |name: &str, id: &str, label: &str, value: &str| {
        html! {
            label.field data-kinds=(kinds_with(name)) {
                (label) " "
                input id=(id) name=(name) list="places" value=(value) placeholder="room number or name" autocomplete="off";
            }
        }
    };
    html! {
        fieldset {
            legend { "Places and details" }
            (place("room", "room", "Room", &form.room))
            (place("from", "from", "From", &form.from))
            (place("to", "to", "To", &form.to))
            label.field data-kinds="transport" { "Object " input #object name="object" value=(form.object) placeholder="a bottle of water"; }
            label.field data-kinds="message" { "Message " textarea #message name="message" rows="3" { (form.message) } }
            label.field data-kinds="telepresence" { "Minutes " input #duration_min name="duration_min" value=(form.duration_min) placeholder="30" inputmode="numeric"; }
        }
    }
}

/// The booking form's time: as soon as possible, at a time, or within a window (`mode`).
fn when_fields(form: &BookForm, mode: &str, steps: &[(String, SimTime)]) -> Markup {
    html! {
        fieldset {
            legend { "When" }
            label { input #when-asap type="radio" name="when_mode" value="asap" checked[mode == "asap"]; " As soon as possible" }
            label { input #when-at type="radio" name="when_mode" value="at" checked[mode == "at"]; " At " (time_select("at_time", "at_time", steps, &form.at_time)) }
            label { input #when-window type="radio" name="when_mode" value="window" checked[mode == "window"]; " Between " (time_select("window_start", "window_start", steps, &form.window_start)) " and " (time_select("window_end", "window_end", steps, &form.window_end)) }
        }
    }
}

fn kinds_with(field: &str) -> &'static str {
    match field {
        "room" => "goto message telepresence",
        _ => "transport escort",
    }
}

fn task_summary(form: &BookForm, locations: &[LocationInfo]) -> String {
    form.to_body()
        .and_then(|b| b.to_spec(locations))
        .map(|s| crate::api::summary(&s))
        .unwrap_or_default()
}

/// The confirmation screen: what would happen, before anything is booked.
pub fn confirm(
    ctx: &PageCtx,
    form: &BookForm,
    locations: &[LocationInfo],
    robot: &str,
    start: SimTime,
    end: SimTime,
) -> Markup {
    layout(
        "Confirm booking",
        Some(ctx),
        "book",
        html! {
            dl #confirmation {
                dt { "Task" } dd #confirm-task { (task_summary(form, locations)) }
                dt { "Robot" } dd #confirm-robot { (robot) }
                dt { "Start" } dd #confirm-start { (format_day_hhmm(start, ctx.zone)) }
                dt { "Estimated end" } dd #confirm-end { (format_day_hhmm(end, ctx.zone)) }
            }
            form #confirm method="post" action="/book/confirm" {
                (hidden_fields(form, ctx.csrf))
                button #confirm-submit type="submit" { "Book it" }
            }
            form method="post" action="/book/edit" {
                (hidden_fields(form, ctx.csrf))
                button.secondary type="submit" { "Change" }
            }
        },
    )
}

/// The request does not fit: why, and the times that would.
pub fn no_fit(
    ctx: &PageCtx,
    form: &BookForm,
    locations: &[LocationInfo],
    reason: &str,
    proposals: &[SimTime],
) -> Markup {
    layout(
        "That time does not fit",
        Some(ctx),
        "book",
        html! {
            p { (task_summary(form, locations)) }
            p.error #nofit-reason { (reason) }
            @if proposals.is_empty() {
                p { "No other time was proposed; try a wider window." }
            } @else {
                p { "These start times would fit:" }
                ul #proposals {
                    @for t in proposals {
                        li {
                            form method="post" action="/book/quote" {
                                (hidden_fields(&form.at(*t), ctx.csrf))
                                button.proposal type="submit" { (format_day_hhmm(*t, ctx.zone)) }
                            }
                        }
                    }
                }
            }
            form method="post" action="/book/edit" {
                (hidden_fields(form, ctx.csrf))
                button.secondary type="submit" { "Change the request" }
            }
        },
    )
}

fn opt_time(t: &Option<String>, zone: Zone) -> String {
    t.as_deref()
        .and_then(|s| parse_rfc3339(s).ok())
        .map(|t| format_day_hhmm(t, zone))
        .unwrap_or_else(|| "—".into())
}

fn bookings_table(
    id: &str,
    rows: &[BookingView],
    ctx: &PageCtx,
    past: bool,
    show_user: bool,
) -> Markup {
    html! {
        table id=(id) {
            thead { tr {
                th { "#" }
                @if show_user { th { "User" } }
                th { "Task" } th { "Robot" } th { "Status" }
                th { "Scheduled start" } th { "Scheduled end" }
                @if past { th { "Actual start" } th { "Actual end" } th { "Outcome" } }
                @else { th {} }
            } }
            tbody {
                @for b in rows {
                    tr id={ "booking-" (b.id) } {
                        td { (b.id) }
                        @if show_user { td { (b.user) } }
                        td.summary { (b.summary) }
                        td { (b.robot.as_deref().unwrap_or("—")) }
                        td.status { (crate::auth::status_name(b.status)) }
                        td { (opt_time(&b.scheduled_start, ctx.zone)) }
                        td { (opt_time(&b.scheduled_end, ctx.zone)) }
                        @if past {
                            td { (opt_time(&b.actual_start, ctx.zone)) }
                            td { (opt_time(&b.actual_end, ctx.zone)) }
                            td.outcome { (b.outcome.as_deref().unwrap_or("")) }
                        } @else {
                            td {
                                form method="post" action={ "/bookings/" (b.id) "/cancel" } {
                                    input type="hidden" name="csrf" value=(ctx.csrf);
                                    button.cancel id={ "cancel-" (b.id) } type="submit" { "Cancel" }
                                }
                            }
                        }
                    }
                }
            }
        }
    }
}

pub fn bookings(
    ctx: &PageCtx,
    all: &[BookingRecord],
    flash: Option<&str>,
    admin_view: bool,
) -> Markup {
    let views: Vec<BookingView> = all.iter().map(booking_view).collect();
    let (past, current): (Vec<_>, Vec<_>) = views.into_iter().partition(|b| b.phase == "past");
    let title = if admin_view {
        "All bookings"
    } else {
        "View Bookings"
    };
    layout(
        title,
        Some(ctx),
        if admin_view { "admin" } else { "bookings" },
        html! {
            @if let Some(f) = flash { p.flash #flash { (f) } }
            h2 { "Current" }
            @if current.is_empty() { p #no-current { "No current bookings." } }
            @else { (bookings_table("current", &current, ctx, false, admin_view)) }
            h2 { "Past" }
            @if past.is_empty() { p #no-past { "No past bookings." } }
            @else { (bookings_table("past", &past, ctx, true, admin_view)) }
            // Statuses follow the booking events live.
            script src="/static/live.js" {}
        },
    )
}

fn floor_svg(floor: &FloorMap, id: &str) -> Markup {
    let [x, _, w, h] = floor.bounds;
    // The page frame is the map frame mirrored in y (see FloorMap), so the view box's top
    // edge is flip_y - (min_y + height) = min_y.
    let vb = format!("{} {} {} {}", x, floor.bounds[1], w, h);
    html! {
        svg id=(id) class="map" viewBox=(vb) data-floor=(floor.level) data-flip=(floor.flip_y())
            xmlns="http://www.w3.org/2000/svg" {
            g.walls { (maud::PreEscaped(&floor.svg_body)) }
            g #overlay {}
        }
    }
}

fn floor_switch(floors: &[FloorMap], current: i32, base: &str) -> Markup {
    html! {
        nav.floors {
            "Floor: "
            @for f in floors {
                a href={ (base) "?floor=" (f.level) } class=[(f.level == current).then_some("active")] { (f.name) }
            }
        }
    }
}

pub fn monitor(
    ctx: &PageCtx,
    floors: &[FloorMap],
    floor: Option<&FloorMap>,
    onboard_urls: &std::collections::BTreeMap<String, String>,
) -> Markup {
    let screens = !onboard_urls.is_empty();
    layout(
        "Monitor Robots",
        Some(ctx),
        "monitor",
        html! {
            @if let Some(f) = floor {
                (floor_switch(floors, f.level, "/monitor"))
                ul #onboard-links hidden {
                    @for (robot, url) in onboard_urls { li data-robot=(robot) data-url=(url) {} }
                }
                div.monitor {
                    (floor_svg(f, "map"))
                    table #robots {
                        thead { tr { th { "Robot" } th { "Floor" } th { "Status" } th { "Battery" } th { "Task" } th { "Step" } th { "Progress" } @if screens { th { "Screen" } } } }
                        tbody {}
                    }
                }
                p.live { "Live: " span #live-status { "connecting…" } }
                script src="/static/live.js" {}
            } @else {
                p { "The building has no floors to show." }
            }
        },
    )
}

/// Telepresence: the robot's state for everyone; the camera and controls for the slot's user.
pub fn telepresence(
    ctx: &PageCtx,
    robot: &str,
    floors: &[FloorMap],
    floor: Option<&FloorMap>,
    drive: Result<(), String>,
) -> Markup {
    layout(
        &format!("Telepresence: {robot}"),
        Some(ctx),
        "telepresence",
        html! {
            @if let Some(f) = floor {
                (floor_switch(floors, f.level, &format!("/telepresence/{robot}")))
            }
            div.telepresence data-robot=(robot) data-drive=(drive.is_ok()) {
                @match &drive {
                    Ok(()) => {
                        div.camera {
                            img #camera alt={ "camera of " (robot) } src={ "/api/robots/" (robot) "/camera" };
                            p.hint { "Click the image to turn toward that point." }
                        }
                        div.controls {
                            div.drive {
                                button.tele #drive-forward data-cmd="forward" { "▲ Forward" }
                                button.tele #drive-left data-cmd="left" { "⟲ Left" }
                                button.tele #drive-stop data-cmd="stop" { "■ Stop" }
                                button.tele #drive-right data-cmd="right" { "⟳ Right" }
                                button.tele #drive-back data-cmd="back" { "▼ Back" }
                            }
                            div.pantilt {
                                button.tele #pan-left data-cmd="pan-left" { "Pan ◀" }
                                button.tele #pan-right data-cmd="pan-right" { "Pan ▶" }
                                button.tele #tilt-up data-cmd="tilt-up" { "Tilt ▲" }
                                button.tele #tilt-down data-cmd="tilt-down" { "Tilt ▼" }
                            }
                            form #say {
                                label { "Say: " input #say-text maxlength="500" placeholder="Hello, I am calling from…"; }
                                button type="submit" { "Speak" }
                            }
                            button.tele #release data-cmd="release" { "End session" }
                            p #tele-status {}
                        }
                    }
                    Err(why) => { p.notice #tele-refused { (why) " You can follow the robot here, but not drive it." } }
                }
            }
            @if let Some(f) = floor {
                p.hint { @if drive.is_ok() { "Click on the map to send the robot there." } }
                (floor_svg(f, "map"))
            }
            table #robots { thead { tr { th { "Robot" } th { "Floor" } th { "Status" } th { "Battery" } th { "Task" } th { "Step" } th { "Progress" } } } tbody {} }
            p.live { "Live: " span #live-status { "connecting…" } }
            script src="/static/live.js" {}
            @if drive.is_ok() { script src="/static/telepresence.js" {} }
        },
    )
}

/// The telepresence entry: which robot is in whose slot.
pub fn telepresence_index(ctx: &PageCtx, slots: &[(String, Option<BookingRecord>)]) -> Markup {
    layout(
        "Telepresence",
        Some(ctx),
        "telepresence",
        html! {
            p { "During a telepresence slot you booked, drive the robot from here. Everyone can follow any robot." }
            ul #tele-robots {
                @for (robot, slot) in slots {
                    li {
                        a href={ "/telepresence/" (robot) } { (robot) }
                        @match slot {
                            Some(b) if b.user == ctx.user.name => { " — your slot (booking " (b.id) ") is under way" }
                            Some(_) => { " — in someone's telepresence slot" }
                            None => { " — no telepresence slot now" }
                        }
                    }
                }
            }
        },
    )
}

/// The admin view: all robots (live) and all bookings.
pub fn admin(ctx: &PageCtx, all: &[BookingRecord]) -> Markup {
    let views: Vec<BookingView> = all.iter().map(booking_view).collect();
    let (past, current): (Vec<_>, Vec<_>) = views.into_iter().partition(|b| b.phase == "past");
    layout(
        "Admin",
        Some(ctx),
        "admin",
        html! {
            h2 { "Robots" }
            table #robots { thead { tr { th { "Robot" } th { "Floor" } th { "Status" } th { "Battery" } th { "Task" } th { "Step" } th { "Progress" } } } tbody {} }
            p.live { "Live: " span #live-status { "connecting…" } }
            h2 { "Current bookings" }
            (bookings_table("current", &current, ctx, false, true))
            h2 { "Past bookings" }
            (bookings_table("past", &past, ctx, true, true))
            p { "Users are managed on the command line: " code { "umr user add | passwd | remove" } "." }
            script src="/static/live.js" {}
        },
    )
}

pub fn error_page(ctx: Option<&PageCtx>, status: u16, detail: &str) -> Markup {
    layout(
        &format!("Error {status}"),
        ctx,
        "",
        html! { p.error #error-detail { (detail) } p { a href="/book" { "Back" } } },
    )
}

/// The booked flash message on View Bookings.
pub fn booked_flash(q: &QuoteView, zone: Zone) -> Option<String> {
    match q {
        QuoteView::Fits {
            booking_id: Some(id),
            robot,
            start,
            end,
        } => {
            let t = |s: &str| {
                parse_rfc3339(s)
                    .map(|t| format_hhmm(t, zone))
                    .unwrap_or_default()
            };
            Some(format!(
                "Booked #{id}: {robot} starts {} and should be done by {}.",
                t(start),
                t(end)
            ))
        }
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ctx_user() -> User {
        User {
            name: "<script>alert(1)</script>".into(),
            admin: false,
        }
    }

    #[test]
    fn everything_rendered_is_escaped() {
        let user = ctx_user();
        let ctx = PageCtx {
            user: &user,
            csrf: "tok\"en",
            zone: Zone::UTC,
        };
        let form = BookForm {
            kind: "message".into(),
            room: "7705".into(),
            message: "<img src=x onerror=alert(1)>".into(),
            ..Default::default()
        };
        let html = confirm(&ctx, &form, &[], "cobot<b>", SimTime(0), SimTime(1)).into_string();
        assert!(!html.contains("<script>alert"), "{html}");
        assert!(!html.contains("<img src=x"), "{html}");
        assert!(!html.contains("cobot<b>"));
        assert!(html.contains("&lt;script&gt;"));
        assert!(html.contains("tok&quot;en"));
    }

    #[test]
    fn form_keeps_only_its_kinds_fields() {
        let f = BookForm {
            kind: "goto".into(),
            room: " 7005 ".into(),
            object: "left over from a transport".into(),
            when_mode: "at".into(),
            at_time: "18:40".into(),
            ..Default::default()
        };
        let b = f.to_body().unwrap();
        assert_eq!(b.room.as_deref(), Some("7005"));
        assert_eq!(b.object, None);
        assert_eq!(b.when.at.as_deref(), Some("18:40"));
        let bad = BookForm {
            when_mode: "soon".into(),
            ..f.clone()
        };
        assert!(bad.to_body().is_err());
        let tp = BookForm {
            kind: "telepresence".into(),
            duration_min: "ten".into(),
            ..f
        };
        assert!(tp.to_body().unwrap_err().detail.contains("whole number"));
    }
}
