"""``replay.html``: the validated run, or the counterexample, step by step in a browser.

The data is the simulator's own recorded run (:class:`~mcsynth.flow.simulate.Trace`,
the one :func:`~mcsynth.flow.validate.validate` returns as the passing
example or the shortest failing run), turned into step rows by
:func:`~mcsynth.flow.validate.trace_rows`, so the replay shows exactly the
run that was validated.  :func:`replay_data` makes the JSON (the flow also
writes it as ``DIR/trace.json``, so ``mcsynth replay DIR`` can redraw it
later); :func:`replay_html` makes one self-contained page of it: inline
CSS, JavaScript and SVG, no network access.

The page shows the map (obstacles, targets with order and deadlines,
one-way lanes), every robot in its colour (:func:`mcsynth.robots.draw.robot_color`),
a time slider, play/pause, and per step a table of each robot's cell,
target, task and command; on a failure the failing step is marked on the
slider, the failure is described, and the blocked robot and what is in its
way are ringed (:func:`mcsynth.robots.draw.blame_marks`).  ``window.mcsynthReplay``
(``setStep(k)``, ``robotCell(name)``) lets a test drive it.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from mcsynth.flow.simulate import Status, Trace
from mcsynth.flow.validate import KIND, Failure, trace_rows
from mcsynth.robots.draw import blame_marks, lane_arrows, robot_color
from mcsynth.robots.scenario import Scenario

__all__ = ["replay_data", "replay_html", "read_replay_data"]


def replay_data(s: Scenario, trace: Trace, failure: Failure | None = None) -> dict[str, Any]:
    """The map, the robots and every step of ``trace`` as JSON-ready data."""
    g = s.grid
    st = Status(int(trace.status))
    data: dict[str, Any] = {
        "name": s.name, "rows": g.rows, "cols": g.cols, "obstacles": sorted(g.obstacles),
        "lanes": [list(e) for e in lane_arrows(g)],
        "robots": [{"name": r.name, "color": robot_color(i)} for i, r in enumerate(s.robots)],
        "targets": [{"name": t.name, "cell": t.cell, "deadline": t.deadline,
                     "after": list(s.predecessors(t.name)), "chain": list(s.chain_of(t.name) or ())}
                    for t in s.targets],
        "status": KIND.get(st, st.name.lower()),
        "fail_step": int(trace.fail_step) if st not in (Status.OK, Status.RUNNING) else None,
        "loop_start": int(trace.loop_start) if trace.loop_start >= 0 else None,
        "reached": {s.target_names[int(k)]: int(v) for k, v in trace.reached.items()
                    if 0 <= int(k) < len(s.target_names)},
        "steps": trace_rows(trace, s.robot_names, s.target_names),
        "marks": [{"robot": s.robot_names[m.robot], "step": m.step, "cell": m.cell,
                   "blocker_cell": m.blocker_cell,
                   "blocker_robot": s.robot_names[m.blocker_robot] if m.blocker_robot >= 0 else None,
                   "text": m.describe(s.robot_names)}
                  for m in blame_marks(s, trace, failure)],
        "failure": None,
    }
    if failure is not None:
        data["failure"] = {"kind": failure.kind, "step": failure.step, "message": failure.message,
                           "blame": failure.blame.message}
    return data


def replay_html(data: dict[str, Any]) -> str:
    """One self-contained HTML page replaying ``data`` (:func:`replay_data`)."""
    payload = json.dumps(data, separators=(",", ":")).replace("</", "<\\/")
    title = f"mcsynth replay: {data.get('name', '')}"
    return (_PAGE.replace("@TITLE@", _escape(title)).replace("@DATA@", payload))


def _escape(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


_PAGE = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<meta http-equiv="Content-Security-Policy" content="default-src 'none'; style-src 'unsafe-inline'; script-src 'unsafe-inline'; img-src data:">
<title>@TITLE@</title>
<style>
body{font:14px/1.35 system-ui,sans-serif;margin:12px;color:#222}
#wrap{display:flex;gap:16px;align-items:flex-start;flex-wrap:wrap}
#map{border:1px solid #333;background:#fff;max-width:96vw;height:auto}
#side{min-width:300px;max-width:560px}
#controls{display:flex;gap:8px;align-items:center;margin:8px 0}
#slider{flex:1;min-width:260px}
#ticks{position:relative;height:8px;margin:0 8px}
#ticks span{position:absolute;top:0;width:3px;height:8px;background:#d00}
table{border-collapse:collapse;font-size:12px}
td,th{border:1px solid #ccc;padding:2px 6px;text-align:left}
tr.fail td{background:#ffe0e0}
#status.fail{color:#c00;font-weight:bold}
.sw{display:inline-block;width:10px;height:10px;border-radius:5px;margin-right:4px}
button{font-size:14px;padding:2px 10px}
</style></head><body>
<h2 id="title"></h2>
<div id="wrap">
<svg id="map" xmlns="http://www.w3.org/2000/svg"></svg>
<div id="side">
<div id="controls"><button id="play" type="button">play</button>
<button id="prev" type="button">&lt;</button><button id="next" type="button">&gt;</button>
<input id="slider" type="range" min="0" value="0" step="1"><span id="stepno"></span></div>
<div id="ticks"></div>
<div id="status"></div>
<table id="state"><thead><tr><th>robot</th><th>cell</th><th>task</th><th>target</th><th>released</th><th>sensors</th><th>command</th></tr></thead><tbody></tbody></table>
<p id="reached"></p>
</div></div>
<script id="replay-data" type="application/json">@DATA@</script>
<script>
(function(){
"use strict";
var D=JSON.parse(document.getElementById("replay-data").textContent);
var NS="http://www.w3.org/2000/svg", C=Math.max(12,Math.min(64,Math.floor(900/Math.max(D.rows,D.cols))));
var svg=document.getElementById("map"), W=D.cols*C, H=D.rows*C;
svg.setAttribute("width",W);svg.setAttribute("height",H);svg.setAttribute("viewBox","0 0 "+W+" "+H);
function el(tag,attrs,parent,text){var e=document.createElementNS(NS,tag);for(var k in attrs)e.setAttribute(k,attrs[k]);
 if(text!==undefined)e.textContent=text;(parent||svg).appendChild(e);return e;}
function xy(cell){return [(cell%D.cols+0.5)*C,(Math.floor(cell/D.cols)+0.5)*C];}
var obst={};D.obstacles.forEach(function(o){obst[o]=1;});
var defs=el("defs",{});
var mk=el("marker",{id:"lane",viewBox:"0 0 10 10",refX:"5",refY:"5",markerWidth:"4",markerHeight:"4",orient:"auto"},defs);
el("path",{d:"M0,0L10,5L0,10z",fill:"#aaa"},mk);
var g0=el("g",{id:"grid"});
for(var r=0;r<D.rows;r++)for(var c=0;c<D.cols;c++){var n=r*D.cols+c;
 el("rect",{x:c*C,y:r*C,width:C,height:C,fill:obst[n]?"#444":"#fff",stroke:"#ccc","stroke-width":0.5},g0);
 if(C>=36&&!obst[n])el("text",{x:c*C+2,y:r*C+10,"font-size":9,fill:"#999"},g0,String(n));}
var gl=el("g",{id:"lanes"});
D.lanes.forEach(function(e){var a=xy(e[0]),b=xy(e[1]),dx=b[0]-a[0],dy=b[1]-a[1];
 var mx=(a[0]+b[0])/2-0.18*dy,my=(a[1]+b[1])/2+0.18*dx;
 el("line",{x1:mx-0.12*dx,y1:my-0.12*dy,x2:mx+0.12*dx,y2:my+0.12*dy,stroke:"#aaa","stroke-width":1,"marker-end":"url(#lane)"},gl);});
var gt=el("g",{id:"targets"}),fs=Math.max(9,Math.min(16,C*0.3));
D.targets.forEach(function(t){var p=xy(t.cell),s=C*0.36,pts=[];
 for(var i=0;i<10;i++){var a=Math.PI/5*i-Math.PI/2,rr=i%2?s*0.45:s;pts.push((p[0]+rr*Math.cos(a)).toFixed(1)+","+(p[1]+rr*Math.sin(a)).toFixed(1));}
 el("polygon",{points:pts.join(" "),fill:"#f5b800",stroke:"#8a6500","stroke-width":0.8,"data-target":t.name},gt);
 var lab=t.name+(t.deadline!==null?" \\u2264"+t.deadline:"");
 el("text",{x:p[0],y:p[1]+((t.cell%D.cols)%2?-C*0.38:C*0.48),"font-size":fs*0.75,"text-anchor":"middle","font-weight":"bold"},gt,lab);});
var gtr=el("g",{id:"trails"}),gm=el("g",{id:"marks"}),gr=el("g",{id:"robots"});
var R=D.robots.length, rad=Math.max(4,C*0.3), trails=[], dots={};
D.robots.forEach(function(rb){trails.push(el("polyline",{fill:"none",stroke:rb.color,"stroke-width":Math.max(1.5,C/18),"stroke-opacity":0.6,points:""},gtr));
 var g=el("g",{"class":"robot","data-robot":rb.name},gr);
 var c=el("circle",{r:rad,fill:rb.color,stroke:"#000","stroke-width":1},g);
 var t=el("text",{"font-size":Math.max(7,rad*0.8),"text-anchor":"middle","dominant-baseline":"central",fill:"#fff","font-weight":"bold"},g,rb.name);
 dots[rb.name]={g:g,c:c,t:t,cell:-1};});
var S=D.steps.length, slider=document.getElementById("slider"), cur=0, timer=null;
slider.max=S-1;
document.getElementById("title").textContent=D.name+": "+(D.failure?D.failure.kind+" at step "+D.failure.step:(D.status==="ok"||D.status==="passed"?"validated run":D.status))+" ("+S+" steps, "+R+" robots)";
var ticks=document.getElementById("ticks"), bad={};
D.marks.forEach(function(m){bad[m.step]=1;});
if(D.fail_step!==null)bad[D.fail_step]=1;
if(D.loop_start!==null&&D.fail_step!==null)for(var k=D.loop_start;k<=D.fail_step;k++)bad[k]=1;
Object.keys(bad).forEach(function(k){var sp=document.createElement("span");sp.style.left=(S>1?100*k/(S-1):0)+"%";sp.title="step "+k;ticks.appendChild(sp);});
function show(k){k=Math.max(0,Math.min(S-1,k|0));cur=k;slider.value=k;
 var row=D.steps[k];document.getElementById("stepno").textContent="step "+k+" / "+(S-1);
 D.robots.forEach(function(rb,i){var st=row[rb.name],p=xy(st.cell),d=dots[rb.name];
  d.cell=st.cell;d.g.setAttribute("data-cell",st.cell);
  d.c.setAttribute("cx",p[0]);d.c.setAttribute("cy",p[1]);d.t.setAttribute("x",p[0]);d.t.setAttribute("y",p[1]);
  var pts=[];for(var j=0;j<=k;j++){var q=xy(D.steps[j][rb.name].cell);pts.push(q[0]+","+q[1]);}trails[i].setAttribute("points",pts.join(" "));});
 while(gm.firstChild)gm.removeChild(gm.firstChild);
 var fail=bad[k]===1, msg="";
 D.marks.forEach(function(m){if(m.step!==k)return;var p=xy(m.cell);
  el("circle",{cx:p[0],cy:p[1],r:rad*1.6,fill:"none",stroke:"#e00","stroke-width":3,"class":"blocked","data-robot":m.robot},gm);
  if(m.blocker_cell>=0){var b=xy(m.blocker_cell);el("line",{x1:p[0],y1:p[1],x2:b[0],y2:b[1],stroke:"#e00","stroke-width":2},gm);
   el("rect",{x:b[0]-C/2+2,y:b[1]-C/2+2,width:C-4,height:C-4,fill:"none",stroke:"#e00","stroke-width":3,"stroke-dasharray":"4 2","class":"in-the-way"},gm);}
  msg+=m.text+". ";});
 var stt=document.getElementById("status");
 if(D.failure&&k===D.fail_step){msg=D.failure.kind+" at step "+D.failure.step+": "+D.failure.message+(D.failure.blame&&D.failure.message.indexOf(D.failure.blame)<0?" \\u2014 blame: "+D.failure.blame:"");}
 stt.textContent=fail?(msg||"counterexample step"):(k===S-1&&!D.failure?"end of the validated run":"");
 stt.className=fail?"fail":"";
 var tb=document.querySelector("#state tbody");while(tb.firstChild)tb.removeChild(tb.firstChild);
 D.robots.forEach(function(rb){var st=row[rb.name],tr=document.createElement("tr");
  var blocked=D.marks.some(function(m){return m.step===k&&m.robot===rb.name;});if(blocked)tr.className="fail";
  [rb.name,st.cell,st.task===null?"-":st.task,st.target,st.released?"yes":"no",st.sensors,st.command].forEach(function(v,j){
   var td=document.createElement("td");if(j===0){var sw=document.createElement("span");sw.className="sw";sw.style.background=rb.color;td.appendChild(sw);}
   td.appendChild(document.createTextNode(String(v)));tr.appendChild(td);});tb.appendChild(tr);});
 var done=[];Object.keys(D.reached).forEach(function(t){if(D.reached[t]<=k)done.push(t+"@"+D.reached[t]);});
 document.getElementById("reached").textContent="reached: "+(done.length?done.join(", "):"none yet");}
function stop(){if(timer!==null){clearInterval(timer);timer=null;}document.getElementById("play").textContent="play";}
document.getElementById("play").onclick=function(){if(timer!==null){stop();return;}if(cur>=S-1)show(0);
 this.textContent="pause";timer=setInterval(function(){if(cur>=S-1){stop();return;}show(cur+1);},Math.max(60,6000/S));};
document.getElementById("prev").onclick=function(){stop();show(cur-1);};
document.getElementById("next").onclick=function(){stop();show(cur+1);};
slider.oninput=function(){stop();show(+slider.value);};
window.mcsynthReplay={setStep:function(k){stop();show(k);return cur;},step:function(){return cur;},steps:S,
 robotCell:function(name){var d=dots[name],cx=+d.c.getAttribute("cx"),cy=+d.c.getAttribute("cy");
  return Math.floor(cy/C)*D.cols+Math.floor(cx/C);}};
show(D.failure&&D.fail_step!==null?D.fail_step:0);
})();
</script></body></html>
"""


def read_replay_data(design_dir: str | Path) -> dict[str, Any]:
    """The run the flow wrote to ``DIR/trace.json`` (:func:`replay_data`)."""
    from mcsynth.errors import McsynthError

    p = Path(design_dir) / "trace.json"
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise McsynthError(f"{p}: no recorded run (a design written by `mcsynth flow` has one "
                           f"when validation ran)") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise McsynthError(f"{p}: cannot read the recorded run: {e}") from None
    if not isinstance(data, dict) or not isinstance(data.get("steps"), list):
        raise McsynthError(f"{p}: not a recorded run (no \"steps\")")
    return data
