/* stlagc report: sortable, filterable, paginated tables over column-oriented JSON.
   No dependencies, no network. Each div.jstable reads the JSON payload of the element
   named by its data-source attribute: {columns, rows, data, sort, toggles, intervals?,
   cards?, page?, example?}. Filter syntax: free text (substring of text columns or agent id),
   or column comparisons such as  robustness<0.2  cluster=1  satisfied=0  relaxed=1. */
(function () {
  "use strict";
  var report = (window.stlagcReport = { tables: {}, ready: false, firstRenderMs: null });
  var BADGE = { error: "bad", warning: "warn", note: "na", ok: "ok", violated: "bad", relaxed: "warn" };
  var ENT = { "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;" };
  function esc(s) { return String(s).replace(/[&<>"]/g, function (c) { return ENT[c]; }); }
  function bound(b) { return b === "inf" ? Infinity : b === "-inf" ? -Infinity : b; }
  function num(v) {
    if (v === null || v === undefined) return "\u2014";
    if (v === "inf" || v === Infinity) return "\u221e";
    if (v === "-inf" || v === -Infinity) return "\u2212\u221e";
    if (v === 0) return "0";
    var a = Math.abs(v), s;
    if (a >= 1e5 || a < 1e-3) s = v.toExponential(2).replace(/\.?0+e/, "e");
    else s = String(+v.toPrecision(4));
    return s.replace("-", "\u2212");
  }
  function ivText(iv) {
    if (!iv) return "";
    var lo = bound(iv[0]), hi = bound(iv[1]);
    if (lo === hi && iv[2] && iv[3]) return "{" + num(iv[0]) + "}";
    var s = (iv[2] ? "[" : "(") + num(iv[0]) + ", " + num(iv[1]) + (iv[3] ? "]" : ")");
    return lo > hi || (lo === hi && !(iv[2] && iv[3])) ? s + " = \u2205" : s;
  }
  function inIv(v, iv) {
    if (!iv || v === null) return true;
    var lo = bound(iv[0]), hi = bound(iv[1]);
    if (lo !== null && (iv[2] ? v < lo : v <= lo)) return false;
    if (hi !== null && (iv[3] ? v > hi : v >= hi)) return false;
    return true;
  }
  function label(s) { /* rho_max -> rho<sub>max</sub>; rho^phi -> rho<sup>phi</sup> */
    return esc(s).replace(/_([^\s(]+)/g, "<sub>$1</sub>").replace(/\^([^\s(]+)/g, "<sup>$1</sup>");
  }

  function unpack(col) { /* {dict, idx} -> plain array */
    if (!col || Array.isArray(col)) return col;
    var d = col.dict, idx = col.idx, out = new Array(idx.length);
    for (var i = 0; i < idx.length; i++) out[i] = d[idx[i]];
    return out;
  }
  function Table(root, spec) {
    for (var key in spec.data) spec.data[key] = unpack(spec.data[key]);
    this.root = root; this.spec = spec; this.n = spec.rows; this.data = spec.data;
    this.cols = spec.columns; this.byKey = {};
    for (var i = 0; i < this.cols.length; i++) this.byKey[this.cols[i].key] = this.cols[i];
    this.sortKey = spec.sort ? spec.sort.key : null;   /* null: the given row order */
    this.sortDir = spec.sort ? spec.sort.dir : 1;
    this.page = 0; this.size = spec.page || 50; this.query = ""; this.toggles = {};
    this.perms = {}; this.view = null;
    this.cards = {};
    (spec.cards || []).forEach(function (c) { this.cards[c] = true; }, this);
    this.build();
    this.refresh();
  }
  Table.prototype.build = function () {
    var self = this, h = [];
    h.push('<div class="tbl-controls"><input type="search" class="tbl-filter" placeholder="Filter: text, or e.g. ' +
      esc(this.filterExample()) + '" aria-label="filter rows">');
    (this.spec.toggles || []).forEach(function (t, k) {
      h.push('<label class="tbl-toggle"><input type="checkbox" data-toggle="' + k + '"> ' + esc(t.label) + "</label>");
    });
    h.push('<span class="tbl-count" aria-live="polite"></span><span class="tbl-problem bad" role="status"></span></div>');
    h.push('<div class="tbl-scroll"><table class="data"><thead><tr>');
    this.cols.forEach(function (c) {
      var cls = c.type === "str" ? "" : ' class="numcol"';
      h.push("<th" + cls + '><button type="button" data-key="' + esc(c.key) + '">' + label(c.label) +
        '<span class="arrow"></span></button></th>');
    });
    h.push("</tr></thead><tbody></tbody></table></div>");
    h.push('<div class="pager"><button type="button" data-go="first" aria-label="first page">\u00ab</button>' +
      '<button type="button" data-go="prev" aria-label="previous page">\u2039</button>' +
      '<span class="tbl-page"></span>' +
      '<button type="button" data-go="next" aria-label="next page">\u203a</button>' +
      '<button type="button" data-go="last" aria-label="last page">\u00bb</button>' +
      '<label>rows per page <select class="tbl-size">' + [10, 25, 50, 100, 500].map(function (k) {
        return "<option" + (k === self.size ? " selected" : "") + ">" + k + "</option>";
      }).join("") + "</select></label></div>");
    this.root.innerHTML = h.join("");
    this.tbody = this.root.querySelector("tbody");
    this.count = this.root.querySelector(".tbl-count");
    this.problem = this.root.querySelector(".tbl-problem");
    this.pageLabel = this.root.querySelector(".tbl-page");
    var timer = null, input = this.root.querySelector(".tbl-filter");
    input.addEventListener("input", function () {
      clearTimeout(timer);
      timer = setTimeout(function () { self.query = input.value; self.page = 0; self.refresh(); }, 120);
    });
    this.root.querySelectorAll("[data-toggle]").forEach(function (cb) {
      cb.addEventListener("change", function () {
        self.toggles[cb.getAttribute("data-toggle")] = cb.checked; self.page = 0; self.refresh();
      });
    });
    this.root.querySelectorAll("th button").forEach(function (b) {
      b.addEventListener("click", function () {
        var k = b.getAttribute("data-key");
        if (k === self.sortKey) self.sortDir = -self.sortDir; else { self.sortKey = k; self.sortDir = 1; }
        self.page = 0; self.refresh();
      });
    });
    this.root.querySelector(".tbl-size").addEventListener("change", function (e) {
      self.size = parseInt(e.target.value, 10); self.page = 0; self.render();
    });
    this.root.querySelectorAll("[data-go]").forEach(function (b) {
      b.addEventListener("click", function () {
        var last = Math.max(0, Math.ceil(self.view.length / self.size) - 1), g = b.getAttribute("data-go");
        self.page = g === "first" ? 0 : g === "last" ? last : g === "prev" ? Math.max(0, self.page - 1) :
          Math.min(last, self.page + 1);
        self.render();
      });
    });
  };
  Table.prototype.filterExample = function () { return this.spec.example || "text"; };
  Table.prototype.sortValues = function (key) {
    var c = this.byKey[key], v = this.data[key], n = this.n;
    if (c.type === "str") return v;
    var out = new Float64Array(n);
    for (var i = 0; i < n; i++) out[i] = v[i] === null || v[i] === undefined ? NaN : +v[i];
    return out;
  };
  Table.prototype.perm = function () {
    var id = this.sortKey + (this.sortDir > 0 ? "+" : "-");
    if (this.perms[id]) return this.perms[id];
    var n = this.n, idx = new Array(n), dir = this.sortDir;
    for (var i = 0; i < n; i++) idx[i] = i;
    if (this.sortKey === null) return (this.perms[id] = idx);
    var v = this.sortValues(this.sortKey);
    var str = this.byKey[this.sortKey].type === "str";
    idx.sort(function (a, b) {
      var x = v[a], y = v[b];
      if (str) return x < y ? -dir : x > y ? dir : a - b;
      var nx = x !== x, ny = y !== y;           /* NaN (null) last in both directions */
      if (nx || ny) return nx && ny ? a - b : nx ? 1 : -1;
      return x < y ? -dir : x > y ? dir : a - b;
    });
    return (this.perms[id] = idx);
  };
  Table.prototype.predicate = function () {
    var self = this, tests = [], words = [];
    this.problems = [];  /* filter tokens that were ignored, and why: shown beside the row count */
    (this.query || "").trim().split(/\s+/).forEach(function (tok) {
      if (!tok) return;
      var m = tok.match(/^([A-Za-z_][\w]*)(<=|>=|!=|<|>|=|:)(.+)$/);  // column filter, e.g. rho<0
      if (m && !self.byKey[m[1]]) {
        self.problems.push("unknown column \u201c" + m[1] + "\u201d (columns: " +
          self.cols.map(function (c) { return c.key; }).join(", ") + ")");
        return;
      }
      if (m) {
        var col = self.data[m[1]], op = m[2], ty = self.byKey[m[1]].type, raw = m[3];
        if (ty === "str") { tests.push(function (i) { return String(col[i]).toLowerCase().indexOf(raw.toLowerCase()) >= 0; }); return; }
        var val = raw === "true" ? 1 : raw === "false" ? 0 : parseFloat(raw);
        if (isNaN(val)) { self.problems.push("\u201c" + raw + "\u201d is not a number (column " + m[1] + ")"); return; }
        tests.push(function (i) {
          var x = col[i]; if (x === null) return op === "!=";
          return op === "<" ? x < val : op === ">" ? x > val : op === "<=" ? x <= val : op === ">=" ? x >= val :
            op === "!=" ? x !== val : x === val;
        });
      } else words.push(tok.toLowerCase());
    });
    (this.spec.toggles || []).forEach(function (t, k) {
      if (!self.toggles[k]) return;
      var col = self.data[t.key];
      tests.push(function (i) { return col[i] === t.value; });
    });
    if (words.length) {
      var texts = this.cols.filter(function (c) { return c.type === "str"; }).map(function (c) { return self.data[c.key]; });
      var ids = this.data.id;
      tests.push(function (i) {
        for (var w = 0; w < words.length; w++) {
          var hit = ids && String(ids[i]) === words[w];
          for (var t = 0; !hit && t < texts.length; t++) hit = String(texts[t][i]).toLowerCase().indexOf(words[w]) >= 0;
          if (!hit) return false;
        }
        return true;
      });
    }
    return tests.length ? function (i) { for (var k = 0; k < tests.length; k++) if (!tests[k](i)) return false; return true; } : null;
  };
  Table.prototype.refresh = function () {
    var p = this.perm(), pred = this.predicate();
    this.view = pred ? p.filter(pred) : p;
    this.render();
  };
  Table.prototype.cell = function (c, i) {
    var v = this.data[c.key][i];
    if (c.type === "str") {
      if (c.badge) return '<td><span class="badge ' + (BADGE[v] || "na") + '">' + esc(v) + "</span></td>";
      var cls = (c.code ? "code" : "") + (c.nowrap ? " nowrap" : "");
      return (cls ? '<td class="' + cls + '">' : "<td>") + esc(v) + "</td>";
    }
    if (c.type === "bool") {
      if (v === null || v === undefined) return '<td class="numcol">\u2014</td>';
      if (c.key === "relaxed") return '<td class="numcol">' + (v ? '<span class="badge warn">relaxed</span>' : '<span class="muted">no</span>') + "</td>";
      return '<td class="numcol"><span class="mark ' + (v ? "ok" : "bad") + '">' + (v ? "\u2713" : "\u2717") + "</span></td>";
    }
    if (c.type === "interval") {
      var iv = (this.spec.intervals || [])[this.data[c.key + "@"][i]];
      var out = iv && !inIv(v, iv);
      return '<td class="numcol' + (out ? " outside" : "") + '"' + (out ? ' title="outside its interval"' : "") + ">" +
        num(v) + (iv ? ' <span class="iv">\u2208 ' + ivText(iv) + "</span>" : "") + "</td>";
    }
    if (c.link && this.cards[v]) return '<td class="numcol"><a href="#agent-' + v + '">' + v + "</a></td>";
    if (c.link && v !== null) /* not plotted: say how to plot it */
      return '<td class="numcol"><a class="noplot" href="#plot-other" title="not plotted: add --focus ' + v +
        '">' + v + "</a></td>";
    var neg = c.key === "robustness" || c.key === "funnel_margin" ? (v !== null && v <= 0 ? " neg" : "") : "";
    return '<td class="numcol' + neg + '">' + (c.type === "int" ? (v === null ? "\u2014" : v) : num(v)) + "</td>";
  };
  Table.prototype.render = function () {
    var v = this.view, pages = Math.max(1, Math.ceil(v.length / this.size));
    if (this.page >= pages) this.page = pages - 1;
    var a = this.page * this.size, b = Math.min(v.length, a + this.size), h = [];
    var sat = this.data.satisfied;
    for (var r = a; r < b; r++) {
      var i = v[r];
      h.push(sat && sat[i] === 0 ? '<tr class="violated">' : "<tr>");
      for (var k = 0; k < this.cols.length; k++) h.push(this.cell(this.cols[k], i));
      h.push("</tr>");
    }
    if (!h.length) h.push('<tr><td class="empty" colspan="' + this.cols.length + '">no matching rows</td></tr>');
    this.tbody.innerHTML = h.join("");
    this.count.textContent = (v.length ? (a + 1) + "\u2013" + b + " of " : "0 of ") + v.length.toLocaleString("en") +
      (v.length !== this.n ? " (filtered from " + this.n.toLocaleString("en") + ")" : "") +
      (v.length === 1 ? " row" : " rows");
    var problems = this.problems || [];
    this.problem.textContent = problems.length ? "ignored: " + problems.join("; ") : "";
    this.root.setAttribute("data-filter-problems", String(problems.length));
    this.pageLabel.textContent = "page " + (this.page + 1) + " of " + pages.toLocaleString("en");
    this.root.setAttribute("data-rows-shown", String(b - a));
    this.root.setAttribute("data-rows-matching", String(v.length));
    var self = this;
    this.root.querySelectorAll("th button").forEach(function (btn) {
      var on = btn.getAttribute("data-key") === self.sortKey;
      btn.parentNode.setAttribute("aria-sort", on ? (self.sortDir > 0 ? "ascending" : "descending") : "none");
      btn.querySelector(".arrow").textContent = on ? (self.sortDir > 0 ? " \u25b2" : " \u25bc") : "";
    });
  };

  /* Plane time slider: input.plane-time-range moves each agent's marker (and heading line) of its
     plot to the sample chosen; the JSON names the svg and holds pixel coordinates per agent. */
  function planeSlider(input) {
    var d = JSON.parse(document.getElementById(input.getAttribute("data-source")).textContent);
    var out = document.getElementById("plane-time-readout-" + d.svg);
    function show() {
      var k = +input.value;
      out.textContent = "t = " + +d.t[k].toPrecision(4);
      d.agents.forEach(function (a) {
        var c = document.getElementById("plane-marker-" + d.svg + "-" + a.id);
        var h = document.getElementById("plane-heading-" + d.svg + "-" + a.id);
        var x = a.x[k], y = a.y[k], ok = x !== null && y !== null;
        c.setAttribute("visibility", ok ? "visible" : "hidden");
        if (h) h.setAttribute("visibility", ok && a.theta[k] !== null ? "visible" : "hidden");
        if (!ok) return;
        c.setAttribute("cx", x); c.setAttribute("cy", y);
        if (h && a.theta[k] !== null) {
          h.setAttribute("x1", x); h.setAttribute("y1", y);
          h.setAttribute("x2", x + d.heading_px * Math.cos(a.theta[k]));
          h.setAttribute("y2", y - d.heading_px * Math.sin(a.theta[k]));
        }
      });
    }
    input.addEventListener("input", show);
    report.planeSliders = report.planeSliders || {};
    report.planeSliders[input.id] = { show: show, data: d };
  }
  function init() {
    document.querySelectorAll("input.plane-time-range[data-source]").forEach(planeSlider);
    document.querySelectorAll("div.jstable[data-source]").forEach(function (root) {
      var src = document.getElementById(root.getAttribute("data-source"));
      try {
        report.tables[root.id] = new Table(root, JSON.parse(src.textContent));
      } catch (e) {
        root.innerHTML = '<p class="note bad">Could not render this table: ' + esc(e.message) + "</p>";
        throw e;
      }
    });
    report.firstRenderMs = performance.now();
    report.ready = true;
    document.documentElement.setAttribute("data-report-ready", "1");
  }
  if (document.readyState === "loading") document.addEventListener("DOMContentLoaded", init); else init();
})();
