// The `statematch play` page client: runs after the viewer (live mode), feeds it the server's frames,
// sends keyboard / gamepad controls as the graph's inputs, and shows the version, bindings, the last
// search and the diagnostics (file:line:col). State for tests is mirrored on <body>: data-play-connected,
// data-graph-version, data-play-state, data-play-diagnostics.
(function play() {
  "use strict";
  var viewer = window.statematchViewer;
  var body = document.body, side = document.getElementById("side");
  function el(tag, text, cls) { var e = document.createElement(tag); if (text !== undefined) e.textContent = text; if (cls) e.className = cls; return e; }
  var style = el("style");
  style.textContent = "#play-diagnostics div { white-space: pre-wrap; margin: 2px 0; } .diag-error { color: #ff8a80; }" +
    " .diag-warning { color: #ffd180; } #play-bindings td:last-child { text-align: left; }" +
    " #play-search td:last-child { word-break: normal; }";
  document.head.appendChild(style);
  var panel = el("div");
  panel.appendChild(el("h2", "Play"));
  var conn = el("div", "connecting…"); conn.id = "play-connection"; panel.appendChild(conn);
  panel.appendChild(el("h2", "Diagnostics"));
  var diagBox = el("div"); diagBox.id = "play-diagnostics"; panel.appendChild(diagBox);
  panel.appendChild(el("h2", "Last search"));
  var searchTable = el("table"); searchTable.id = "play-search"; panel.appendChild(searchTable);
  panel.appendChild(el("h2", "Controls"));
  var bindTable = el("table"); bindTable.id = "play-bindings"; panel.appendChild(bindTable);
  side.insertBefore(panel, side.children[2] || null);

  var bindings = [], cycle = {}, held = {}, pressed = {}, lastSent = "", version = 0;
  function showDiagnostics(list) {
    diagBox.textContent = "";
    body.setAttribute("data-play-diagnostics", String(list.length));
    if (!list.length) { diagBox.appendChild(el("div", "none")); return; }
    list.forEach(function (d) {
      var line = d.where + "  " + d.severity + (d.code ? " " + d.code : "") + ": " + d.message + (d.hint ? "\n  hint: " + d.hint : "");
      diagBox.appendChild(el("div", line, "diag-" + d.severity));
    });
  }
  function showBindings(list) {
    bindings = list; bindTable.textContent = "";
    list.forEach(function (b) {
      var tr = el("tr");
      tr.appendChild(el("td", b.keys.map(function (k) { return k.length === 1 ? k.toUpperCase() : k; }).concat(b.buttons).join(" ")));
      tr.appendChild(el("td", b.input + " (" + b.kind + ")"));
      bindTable.appendChild(tr);
    });
  }
  function showSearch(s, t) {
    searchTable.textContent = "";
    var rows = [["at", t.toFixed(2) + " s"], ["reason", s.reason || "–"], ["status", s.status],
                ["clip", (s.clip || "–") + " @ " + (s.clip_time === null ? "–" : s.clip_time.toFixed(2) + " s")],
                ["cost", s.cost === null ? "–" : s.cost.toFixed(3)]];
    Object.keys(s.channel_costs || {}).sort(function (a, b) { return s.channel_costs[b] - s.channel_costs[a]; })
      .forEach(function (k) { rows.push(["· " + k, s.channel_costs[k].toFixed(3)]); });
    Object.keys(s.bias || {}).forEach(function (k) { if (s.bias[k]) rows.push(["bias " + k, s.bias[k].toFixed(3)]); });
    rows.push(["candidates", s.candidates + " / " + s.considered]);
    rows.forEach(function (r) { var tr = el("tr"); tr.appendChild(el("td", r[0])); tr.appendChild(el("td", String(r[1]))); searchTable.appendChild(tr); });
  }
  function onHello(msg) {
    // Another skeleton (the first graph that loads, or a new database): the page is rebuilt for it.
    if (msg.names && viewer && msg.names.length !== viewer.joints) { location.reload(); return; }
    version = msg.graph_version;
    body.setAttribute("data-graph-version", String(version));
    body.setAttribute("data-play-state", msg.state || "");
    showDiagnostics(msg.diagnostics || []);
    showBindings(msg.bindings || []);
    conn.textContent = "connected · graph version " + version + (msg.running ? "" : " · not running (fix the errors)");
  }

  // ---- controls ----
  function keyName(ev) { var k = ev.key === " " ? "space" : ev.key.toLowerCase(); return k; }
  window.addEventListener("keydown", function (ev) {
    var k = keyName(ev);
    if (ev.target && (ev.target.tagName === "INPUT" || ev.target.tagName === "SELECT")) return;
    if (!held[k]) pressed[k] = true;
    held[k] = true;
    if (k === "space" || k.indexOf("arrow") === 0) ev.preventDefault();
    send();
  });
  window.addEventListener("keyup", function (ev) { delete held[keyName(ev)]; send(); });
  window.addEventListener("blur", function () { held = {}; send(); });
  var padHeld = {};
  function pollPad() {
    var pads = navigator.getGamepads ? navigator.getGamepads() : [], pad = null;
    for (var i = 0; i < pads.length; i++) if (pads[i]) { pad = pads[i]; break; }
    if (!pad) return null;
    pad.buttons.forEach(function (b, i) {
      var name = "button" + i;
      if (b.pressed && !padHeld[name]) pressed[name] = true;
      padHeld[name] = b.pressed;
    });
    var x = pad.axes[0] || 0, y = -(pad.axes[1] || 0);
    return Math.hypot(x, y) > 0.2 ? [x, y] : null;
  }
  function down(b) {
    return b.keys.some(function (k) { return held[k]; }) || b.buttons.some(function (x) { return padHeld[x]; });
  }
  function hit(b) { return b.keys.some(function (k) { return pressed[k]; }) || b.buttons.some(function (x) { return pressed[x]; }); }
  function stickFrom(b, pad) {
    if (pad && b.buttons.indexOf("left_stick") >= 0) return pad;
    var k = b.keys, x = 0, y = 0;
    if (k.length >= 4) {
      y = (held[k[0]] || (k[0] === "w" && held.arrowup) ? 1 : 0) - (held[k[2]] || (k[2] === "s" && held.arrowdown) ? 1 : 0);
      x = (held[k[3]] || (k[3] === "d" && held.arrowright) ? 1 : 0) - (held[k[1]] || (k[1] === "a" && held.arrowleft) ? 1 : 0);
    }
    var n = Math.hypot(x, y);
    if (n < 1e-6) return [0, 0];
    var speed = held.shift ? 1.0 : 0.5;
    return [x / n * speed, y / n * speed];
  }
  function inputs() {
    var pad = pollPad(), out = {};
    bindings.forEach(function (b, i) {
      if (b.kind === "stick") { if (i === 0) out[b.input] = stickFrom(b, pad); }
      else if (b.kind === "press") { if (hit(b)) out[b.input] = true; }
      else if (b.kind === "hold") out[b.input] = down(b) ? b.values[1] : b.values[0];
      else if (b.kind === "cycle") {
        if (hit(b)) cycle[b.input] = ((cycle[b.input] || 0) + 1) % b.values.length;
        out[b.input] = b.values[cycle[b.input] || 0];
      } else if (b.kind === "step") {
        var v = cycle[b.input] === undefined ? (b.values.length ? b.values[0] : 0) : cycle[b.input];
        if (hit(b)) { v += 1; if (b.values.length && v > b.values[1]) v = b.values[0]; }
        cycle[b.input] = v; out[b.input] = v;
      }
    });
    if (viewer) out.camera_yaw = Math.round(viewer.cameraYaw() * 1000) / 1000;
    pressed = {};
    return out;
  }
  var ws = null;
  function send() {
    if (!ws || ws.readyState !== 1) return;
    var values = inputs(), text = JSON.stringify(values);
    if (text === lastSent) return;
    lastSent = text;
    ws.send(JSON.stringify({ type: "input", values: values }));
  }
  setInterval(send, 50);

  // ---- connection ----
  function connect() {
    ws = new WebSocket((location.protocol === "https:" ? "wss://" : "ws://") + location.host + "/ws");
    ws.onopen = function () { body.setAttribute("data-play-connected", "1"); lastSent = ""; };
    ws.onclose = function () {
      body.setAttribute("data-play-connected", "0");
      conn.textContent = "disconnected (is `statematch play` still running?)";
    };
    ws.onmessage = function (ev) {
      var msg = JSON.parse(ev.data);
      if (msg.type === "hello" || msg.type === "reload") {
        onHello(msg);
      } else if (msg.type === "frame") {
        if (viewer) viewer.append(msg);
        body.setAttribute("data-play-state", msg.state);
        if (msg.search) showSearch(msg.search, msg.t);
      }
    };
  }
  connect();
})();
