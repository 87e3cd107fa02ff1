#!/usr/bin/env python3
"""What `serve --sync` costs and what it keeps (issue "Faults that lose nothing silently", item 7),
standard library only:

    python3 docs/experiments/sync_check.py [PACKLINE] [--sync]

`serve --record` on one line; 200 parcels of 10 cm scanned and placed one by one (no bin
closes, which flush the log anyway), each `placed` round trip timed; then SIGKILL right after
the last ack, and `inspect` counts the placements the log kept. Without `--sync` the ones
since the last flush (at most the last 2 s) are lost; with it, none.
"""
import json, socket, subprocess, sys, time, os, signal, tempfile
args=sys.argv[1:]
BIN=args[0] if args and not args[0].startswith('--') else 'target/release/packline'
extra=[a for a in args if a.startswith('--')]
def run(n=200):
    log=os.path.join(tempfile.mkdtemp(), "sync.mcap")
    if os.path.exists(log): os.remove(log)
    p=subprocess.Popen([BIN,"serve","--listen","127.0.0.1:0","--record",log]+extra,stdout=subprocess.PIPE,stderr=subprocess.DEVNULL,text=True)
    addr=p.stdout.readline().split("listening on ")[1].split(": ")[0]; h,pt=addr.rsplit(":",1)
    s=socket.create_connection((h,int(pt))); f=s.makefile("r")
    def call(v):
        s.sendall((json.dumps(v)+"\n").encode()); return json.loads(f.readline())
    ms=[]
    for i in range(n):
        call({"type":"scan","id":f"p{i}","dims":[10,10,10]})
        t=time.perf_counter(); r=call({"type":"placed","id":f"p{i}","x":(i%9)*10,"y":(i//9%8)*10,"orientation":0}); ms.append((time.perf_counter()-t)*1e3)
        assert r["type"]=="ack",r
    os.kill(p.pid, signal.SIGKILL); p.wait()
    out=subprocess.run([BIN,"inspect",log],capture_output=True,text=True).stdout
    dec=[l for l in out.splitlines() if "/line/1/decision" in l]
    ms.sort()
    print(extra, "placed round trip median %.3f ms p99 %.3f ms;" % (ms[len(ms)//2], ms[int(len(ms)*0.99)]), dec)
run()
