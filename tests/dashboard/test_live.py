"""The live source (LiveSession): OOTX frames over a TCP 'UART' and FPGA words over UDP, as
`make sim` and a board send them; the page shows the decoded ids, the session's state and
poses once the stations are located from the resting object."""
import socket
import struct
import threading
import time
import zlib

import numpy as np
from selenium.webdriver.common.by import By

from software.darkroom import scenarios
from software.darkroom.objects import assign_channels, save_objects
from software.darkroom.ootx import build_payload
from software.darkroom.sim import Simulator, hits_to_words, static, words_to_packets
from software.dashboard.sources import OOTX_IDS, LiveSource
from tests.soc.conftest import free_port

from .conftest import wait_js


def _uart_frame(station, payload):
    # the OOTX UART bridge's framing (cores/lighthouse/uart.py)
    return b"\xA5\x5A" + bytes([station]) + struct.pack(">H", len(payload)) + payload + \
        struct.pack(">I", zlib.crc32(payload))


def _ootx_server(port, stop):
    srv = socket.create_server(("127.0.0.1", port))
    srv.settimeout(10)
    conn, _ = srv.accept()
    stations = scenarios.two_stations()
    while not stop.is_set():
        for s, ident in zip(stations, OOTX_IDS):
            conn.sendall(_uart_frame(s.index, build_payload(ident, s.index, s.cal)))
        stop.wait(0.5)
    conn.close()
    srv.close()


def test_live_session_source(browser, serve, tmp_path):
    obj = assign_channels([scenarios.box_object(size=(0.3, 0.2, 0.15))])[0]
    save_objects([obj], tmp_path / "box.json")
    udp, tcp = free_port(), free_port()
    stop = threading.Event()
    threading.Thread(target=_ootx_server, args=(tcp, stop), daemon=True).start()
    time.sleep(0.2)
    src = LiveSource(tmp_path / "box.json", ("127.0.0.1", udp), f"socket://127.0.0.1:{tcp}")
    src.SILENT_S = 2.0
    try:
        dash = serve(src)
        browser.get(dash.url)
        shown = wait_js(browser, "(() => { const t = [...document.querySelectorAll('#ootx td.ootxid')]"
                                 ".map(e => e.textContent); return t.every(x => x !== '-') && t; })()",
                        20, "OOTX ids from the UART stream")
        assert shown == [f"0x{i:08X}" for i in OOTX_IDS]
        # the object at rest in front of the stations: 2 s of words, sent as DRT1 datagrams
        hits = Simulator(scenarios.two_stations(), [obj], {obj.id: static(np.eye(3), scenarios.TARGET)},
                         noise_rad=20e-6).run(0.0, 2.0)
        t_us, words = hits_to_words(hits, [obj])
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            for p in words_to_packets(t_us, words):
                s.sendto(p, ("127.0.0.1", udp))
                time.sleep(0.002)
        wait_js(browser, "document.getElementById('state').textContent.startsWith('tracking')", 20,
                "stations located")
        wait_js(browser, "window.dash.poses > 0", 20, "a live pose")
        # the resting object defines the world frame: its pose is the origin
        pos = browser.execute_script("return window.dash.lastPose.box.position")
        assert np.linalg.norm(pos) < 0.01
        wait_js(browser, "window.dash.scene.stations.length === 2", 10, "located stations in the 3D view")
        browser.save_screenshot(str(tmp_path / "live.png"))
        # the calibration panel on the session's tracked angles: the resting object (the world
        # frame) locates both stations where the session did from its first 0.5 s (20 urad
        # noise at ~2.5 m: sub-millimetre; allowed 10 mm)
        browser.execute_script("document.getElementById('calibname').value = 'station-poses';"
                               "document.getElementById('calibwindow').value = '1';")
        browser.find_element(By.ID, "calibfit").click()
        m = wait_js(browser, "window.dash.calib && window.dash.calib.fit === 'station-poses' && window.dash.calib",
                    60, "station poses from the live angles")
        assert m["reference"] is None and [s["station"] for s in m["stations"]] == ["A", "B"]
        for s, loc in zip(m["stations"], src.session.stations):
            assert np.linalg.norm(np.array(s["position"]) - loc.t) < 0.01, (s, loc.t)
        # the words stop (the board or the simulation went away): an error in the page
        wait_js(browser, "[...document.querySelectorAll('#errors .error')]"
                         ".some(e => e.textContent.includes('no datagram'))", 15, "source gone")
    finally:
        stop.set()
