openapi: 3.0.3
info:
  title: UMR interface API
  version: "1"
  description: >
    The JSON API of the UMR booking site (the interface agent). Every page action has an
    endpoint here. See docs/web-api.md for the rules (CSRF for cookie sessions, rate limit,
    who may do what, time formats).
servers:
  - url: http://127.0.0.1:8080
security:
  - bearer: []
  - cookie: []
components:
  securitySchemes:
    bearer:
      type: http
      scheme: bearer
      description: The token from POST /api/login.
    cookie:
      type: apiKey
      in: cookie
      name: umr_session
      description: >
        The pages' session cookie; state-changing requests with it must send the session's CSRF
        token in the X-CSRF-Token header.
  parameters:
    bookingId:
      name: id
      in: path
      required: true
      schema: {type: integer, format: int64, minimum: 0}
    robotId:
      name: id
      in: path
      required: true
      schema: {type: string, pattern: "^[A-Za-z0-9_-]{1,64}$"}
  responses:
    Error:
      description: A refusal.
      content:
        application/json:
          schema: {$ref: "#/components/schemas/Error"}
  schemas:
    Error:
      type: object
      required: [error, detail]
      properties:
        error:
          type: string
          enum: [bad_request, unauthorized, forbidden, not_found, conflict, does_not_fit, too_many_requests, unavailable, internal]
        detail: {type: string}
        retry_after_s: {type: integer, description: "429 only"}
        reason: {type: string, description: "does_not_fit only"}
        conflicts: {type: array, items: {type: integer}}
        proposals: {type: array, items: {type: string, format: date-time}}
    Login:
      type: object
      additionalProperties: false
      required: [username, password]
      properties:
        username: {type: string, pattern: "^[A-Za-z0-9_-]{1,64}$"}
        password: {type: string, minLength: 1, maxLength: 1024}
    When:
      description: Exactly one of asap, at, window. Times are "HH:MM" (building time zone, sim clock's day) or RFC 3339.
      type: object
      additionalProperties: false
      properties:
        asap: {type: boolean, enum: [true]}
        at: {type: string, example: "18:40"}
        window:
          type: array
          minItems: 2
          maxItems: 2
          items: {type: string}
    BookingBody:
      type: object
      additionalProperties: false
      required: [kind, when]
      properties:
        kind: {type: string, enum: [goto, transport, message, escort, telepresence]}
        room: {type: string, description: "goto, message, telepresence"}
        from: {type: string, description: "transport, escort"}
        to: {type: string, description: "transport, escort"}
        object: {type: string, maxLength: 500, description: "transport"}
        message: {type: string, maxLength: 500, description: "message"}
        duration_min: {type: integer, minimum: 1, maximum: 240, description: "telepresence (default 30)"}
        when: {$ref: "#/components/schemas/When"}
      example:
        kind: transport
        from: "7705"
        to: "7005"
        object: a bottle of water
        when: {asap: true}
    Quote:
      type: object
      required: [outcome]
      properties:
        outcome: {type: string, enum: [fits, does_not_fit]}
        booking_id: {type: integer, description: "set when booked"}
        robot: {type: string}
        start: {type: string, format: date-time}
        end: {type: string, format: date-time}
        reason: {type: string}
        conflicts: {type: array, items: {type: integer}}
        proposals: {type: array, items: {type: string, format: date-time}}
    Booking:
      type: object
      properties:
        id: {type: integer}
        user: {type: string}
        kind: {type: string}
        task: {type: object, description: "the TaskSpec, tagged by kind"}
        summary: {type: string}
        status: {type: string, enum: [requested, scheduled, executing, completed, failed, cancelled, aborted]}
        phase: {type: string, enum: [current, past]}
        robot: {type: string, nullable: true}
        scheduled_start: {type: string, format: date-time, nullable: true}
        scheduled_end: {type: string, format: date-time, nullable: true}
        actual_start: {type: string, format: date-time, nullable: true}
        actual_end: {type: string, format: date-time, nullable: true}
        outcome: {type: string, nullable: true, description: "success, or what stopped it"}
    Location:
      type: object
      properties:
        name: {type: string}
        kind: {type: string}
        floor: {type: integer}
        x: {type: number}
        y: {type: number}
    Robot:
      type: object
      properties:
        state:
          type: object
          description: RobotState (robot, stamp, floor, pose {x, y, theta}, battery 0..1, status, booking_id, step, progress, path)
        plan: {type: object, nullable: true}
        trail:
          type: array
          items: {type: array, items: {type: number}, minItems: 2, maxItems: 2}
    Teleop:
      type: object
      required: [command]
      properties:
        command: {type: string, enum: [drive, camera, go_to, say, release]}
        twist:
          type: object
          properties: {vx: {type: number}, vy: {type: number}, omega: {type: number}}
        pan: {type: number}
        tilt: {type: number}
        floor: {type: integer}
        x: {type: number}
        y: {type: number}
        text: {type: string, maxLength: 500}
paths:
  /api/login:
    post:
      summary: Log in; the token for Authorization Bearer.
      security: []
      requestBody:
        required: true
        content: {application/json: {schema: {$ref: "#/components/schemas/Login"}}}
      responses:
        "200":
          description: Logged in.
          content:
            application/json:
              schema:
                type: object
                properties: {token: {type: string}, user: {type: string}, admin: {type: boolean}}
        "400": {$ref: "#/components/responses/Error"}
        "401": {$ref: "#/components/responses/Error"}
        "429": {$ref: "#/components/responses/Error"}
        "503": {$ref: "#/components/responses/Error"}
  /api/logout:
    post:
      summary: End this session.
      responses:
        "200": {description: Logged out.}
        "401": {$ref: "#/components/responses/Error"}
        "403": {$ref: "#/components/responses/Error"}
  /api/me:
    get:
      summary: Who is logged in, and the session's CSRF token.
      responses:
        "200":
          description: The user.
          content:
            application/json:
              schema:
                type: object
                properties: {user: {type: string}, admin: {type: boolean}, csrf: {type: string}}
        "401": {$ref: "#/components/responses/Error"}
  /api/locations:
    get:
      summary: Every place a task can name.
      responses:
        "200":
          description: The places.
          content:
            application/json:
              schema:
                type: object
                properties: {locations: {type: array, items: {$ref: "#/components/schemas/Location"}}}
        "401": {$ref: "#/components/responses/Error"}
  /api/floors:
    get:
      summary: The floors and their maps.
      responses:
        "200": {description: "{floors: [{level, name, bounds, svg}]}"}
        "401": {$ref: "#/components/responses/Error"}
  /maps/{file}:
    get:
      summary: A floor's map as SVG (file is LEVEL.svg).
      parameters:
        - {name: file, in: path, required: true, schema: {type: string, example: 7.svg}}
      responses:
        "200": {description: The map., content: {image/svg+xml: {}}}
        "401": {$ref: "#/components/responses/Error"}
        "404": {$ref: "#/components/responses/Error"}
  /api/quote:
    post:
      summary: Would this booking fit? Nothing is stored.
      requestBody:
        required: true
        content: {application/json: {schema: {$ref: "#/components/schemas/BookingBody"}}}
      responses:
        "200":
          description: It fits (robot, start, end) or not (reason, proposals).
          content: {application/json: {schema: {$ref: "#/components/schemas/Quote"}}}
        "400": {$ref: "#/components/responses/Error"}
        "401": {$ref: "#/components/responses/Error"}
        "403": {$ref: "#/components/responses/Error"}
        "503": {$ref: "#/components/responses/Error"}
  /api/bookings:
    get:
      summary: The caller's bookings (an admin's all=true, everyone's), newest first.
      parameters:
        - {name: all, in: query, schema: {type: boolean}}
      responses:
        "200":
          description: The bookings.
          content:
            application/json:
              schema:
                type: object
                properties: {bookings: {type: array, items: {$ref: "#/components/schemas/Booking"}}}
        "400": {$ref: "#/components/responses/Error"}
        "401": {$ref: "#/components/responses/Error"}
        "403": {$ref: "#/components/responses/Error"}
        "503": {$ref: "#/components/responses/Error"}
    post:
      summary: Book it if it fits.
      requestBody:
        required: true
        content: {application/json: {schema: {$ref: "#/components/schemas/BookingBody"}}}
      responses:
        "201":
          description: Booked.
          content: {application/json: {schema: {$ref: "#/components/schemas/Quote"}}}
        "400": {$ref: "#/components/responses/Error"}
        "401": {$ref: "#/components/responses/Error"}
        "403": {$ref: "#/components/responses/Error"}
        "409": {$ref: "#/components/responses/Error"}
        "503": {$ref: "#/components/responses/Error"}
  /api/bookings/{id}:
    parameters: [{$ref: "#/components/parameters/bookingId"}]
    get:
      summary: One booking (yours, or any for an admin).
      responses:
        "200":
          description: The booking.
          content: {application/json: {schema: {$ref: "#/components/schemas/Booking"}}}
        "400": {$ref: "#/components/responses/Error"}
        "401": {$ref: "#/components/responses/Error"}
        "403": {$ref: "#/components/responses/Error"}
        "404": {$ref: "#/components/responses/Error"}
    delete:
      summary: Cancel a booking (an executing one is aborted at once).
      responses:
        "200": {description: "{cancelled: id, booking}"}
        "400": {$ref: "#/components/responses/Error"}
        "401": {$ref: "#/components/responses/Error"}
        "403": {$ref: "#/components/responses/Error"}
        "404": {$ref: "#/components/responses/Error"}
        "409": {$ref: "#/components/responses/Error"}
        "503": {$ref: "#/components/responses/Error"}
  /api/robots:
    get:
      summary: Every robot heard from, with plan and trail.
      responses:
        "200":
          description: The robots.
          content:
            application/json:
              schema:
                type: object
                properties: {robots: {type: array, items: {$ref: "#/components/schemas/Robot"}}}
        "401": {$ref: "#/components/responses/Error"}
  /api/robots/{id}/teleop:
    parameters: [{$ref: "#/components/parameters/robotId"}]
    post:
      summary: A telepresence command (only the user of the slot under way).
      requestBody:
        required: true
        content: {application/json: {schema: {$ref: "#/components/schemas/Teleop"}}}
      responses:
        "202": {description: Sent.}
        "400": {$ref: "#/components/responses/Error"}
        "401": {$ref: "#/components/responses/Error"}
        "403": {$ref: "#/components/responses/Error"}
        "404": {$ref: "#/components/responses/Error"}
        "503": {$ref: "#/components/responses/Error"}
  /api/robots/{id}/camera:
    parameters: [{$ref: "#/components/parameters/robotId"}]
    get:
      summary: One camera image (only the user of the slot under way).
      parameters:
        - {name: pan, in: query, schema: {type: number}}
        - {name: tilt, in: query, schema: {type: number}}
        - {name: width, in: query, schema: {type: integer, minimum: 16, maximum: 1920}}
        - {name: height, in: query, schema: {type: integer, minimum: 16, maximum: 1920}}
        - {name: format, in: query, schema: {type: string, enum: [png, jpeg]}}
      responses:
        "200": {description: The image., content: {image/png: {}, image/jpeg: {}}}
        "400": {$ref: "#/components/responses/Error"}
        "401": {$ref: "#/components/responses/Error"}
        "403": {$ref: "#/components/responses/Error"}
        "404": {$ref: "#/components/responses/Error"}
        "503": {$ref: "#/components/responses/Error"}
  /api/robots/{id}/obstacles:
    parameters: [{$ref: "#/components/parameters/robotId"}]
    get:
      summary: What the robot's depth camera sees, map frame ({robot, floor, stamp, points}), or null.
      responses:
        "200": {description: The obstacle points.}
        "401": {$ref: "#/components/responses/Error"}
        "404": {$ref: "#/components/responses/Error"}
  /api/events:
    get:
      summary: Server-sent events — robot (every robot), booking (yours; all for an admin), lagged.
      responses:
        "200": {description: An event stream., content: {text/event-stream: {}}}
        "401": {$ref: "#/components/responses/Error"}
