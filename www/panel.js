// The control panel (www/index.html's form): skin, compare (split view, overlay), the
// lights (a list to add, remove and select from; the selected light's controls) and the
// overlay's colour scale and the readout beside the canvas. Every change goes through
// the state JSON (docs/share-link.md), so what the panel shows is what a link restores.
// Text from the face or the state is only ever set as textContent.

const hex = (c) => '#' + c.map((v) => Math.round(Math.min(1, Math.max(0, v)) * 255).toString(16).padStart(2, '0')).join('');
const rgb = (h) => [1, 3, 5].map((i) => parseInt(h.slice(i, i + 2), 16) / 255);
const MAX_LIGHTS = 8;

export function bindPanel(ctx) {
  const form = document.getElementById('controls');
  const f = form.elements;
  const legend = document.getElementById('legend');
  const divider = document.getElementById('divider');
  const readout = document.getElementById('readout');
  let selected = { kind: 'stripes', index: 0 };
  // Each slider shows its value and unit beside it (data-unit in index.html).
  const sliders = [...form.querySelectorAll('input[type=range]')].map((input) => {
    const out = document.createElement('output');
    input.after(out);
    return { input, out };
  });
  const showValues = () => {
    for (const { input, out } of sliders) {
      const v = Number(input.value), unit = input.dataset.unit ?? '';
      const digits = Number(input.step) < 1 ? (Number(input.step) < 0.1 ? 2 : 1) : 0;
      out.textContent = unit === 'stops' ? `${v > 0 ? '+' : ''}${v.toFixed(1)} stops`
        : unit === '' ? `${Math.round(v * 100)} %`
          : `${v.toFixed(digits)}${unit === '°' || unit === '×' ? '' : ' '}${unit}`;
    }
  };

  const selection = () => {
    const s = ctx.state();
    const list = selected.kind === 'stripes' ? s.stripes : s.spots;
    return selected.index < list.length ? selected : null;
  };

  function sync() {
    const s = ctx.state();
    f.mode.value = s.mode;
    f.subsurface.checked = s.subsurface;
    f.shadows.checked = s.shadows;
    f.exposure.value = Math.log2(s.exposure);
    f.split.checked = !!s.split;
    if (s.split) f.split_mode.value = s.split.mode;
    f.overlay.value = s.overlay ? s.overlay.map : '';
    f.overlay_channel.replaceChildren(...(s.overlay?.map === 'mask' ? ['Y'] : ['R', 'G', 'B']).map((c) => new Option(c, c)));
    if (s.overlay) { f.overlay_channel.value = s.overlay.channel; f.overlay_opacity.value = s.overlay.opacity; }
    // The lights' list.
    if (!selection()) selected = s.stripes.length ? { kind: 'stripes', index: 0 } : { kind: 'spot', index: 0 };
    f.light.replaceChildren(
      ...s.stripes.map((_, i) => new Option(`stripes ${i + 1}`, `stripes:${i}`)),
      ...s.spots.map((_, i) => new Option(`spotlight ${i + 1}`, `spot:${i}`)),
    );
    const light = selection();
    document.getElementById('remove-light').disabled = !light;
    document.getElementById('add-stripes').disabled = s.stripes.length >= MAX_LIGHTS;
    document.getElementById('add-spot').disabled = s.spots.length >= MAX_LIGHTS;
    for (const el of form.querySelectorAll('[data-kind]')) el.hidden = !light || el.dataset.kind !== light.kind;
    if (light) {
      f.light.value = `${light.kind}:${light.index}`;
      const l = light.kind === 'stripes' ? s.stripes[light.index] : s.spots[light.index];
      f.light_yaw.value = l.at.yaw_deg; f.light_pitch.value = l.at.pitch_deg;
      f.light_intensity.value = l.intensity; f.light_colour.value = hex(l.colour);
      if (light.kind === 'stripes') {
        f.stripe_angle.value = l.angle_deg; f.stripe_period.value = l.period_px;
        f.stripe_width.value = l.width_px; f.stripe_phase.value = l.phase_px;
      } else {
        f.spot_cone.value = l.cone_deg; f.spot_softness.value = l.softness_deg;
      }
    }
    placeDivider(s);
    showLegend();
    showValues();
  }

  // Over the canvas only, however the page is laid out.
  function placeDivider(s) {
    divider.hidden = !s.split;
    if (!s.split) return;
    const r = ctx.canvas.getBoundingClientRect();
    divider.style.left = `${s.split.at * r.width}px`;
    divider.style.height = `${r.height}px`;
  }

  function showLegend() {
    const l = ctx.viewer ? JSON.parse(ctx.viewer.legend()) : null;
    legend.hidden = !l;
    if (!l) return;
    document.getElementById('legend-title').textContent = l.kind === 'scale' ? `${l.title}, ${l.unit}` : 'why pixels were not fitted';
    const bar = document.getElementById('legend-bar');
    const items = document.getElementById('legend-items');
    bar.hidden = l.kind !== 'scale';
    document.getElementById('legend-ends').hidden = l.kind !== 'scale';
    items.replaceChildren();
    if (l.kind === 'scale') {
      const g = bar.getContext('2d');
      const grad = g.createLinearGradient(0, 0, bar.width, 0);
      l.stops.forEach((c, i) => grad.addColorStop(i / (l.stops.length - 1), c));
      g.fillStyle = grad;
      g.fillRect(0, 0, bar.width, bar.height);
      document.getElementById('legend-min').textContent = l.min.toPrecision(3);
      document.getElementById('legend-max').textContent = l.max.toPrecision(3);
    } else {
      for (const item of l.items) {
        const li = document.createElement('li');
        const swatch = document.createElement('span');
        swatch.className = 'swatch';
        swatch.style.background = item.colour;
        li.append(swatch, `${item.code}: ${item.reason} (${item.texels} px)`);
        items.append(li);
      }
    }
  }

  function showProbe(p) {
    if (!p) { readout.textContent = 'Not on the face.'; return; }
    const v = p.values;
    const three = (m, digits = 3) => (v[m] ? ['R', 'G', 'B'].map((c) => Number(v[m][c]).toPrecision(digits)).join(' / ') : '–');
    readout.textContent = [
      `texel ${p.texel[0]}, ${p.texel[1]}: ${p.reason}`,
      `sigma_a   ${three('sigma_a')} 1/mm`,
      `sigma_s'  ${three('sigma_s_prime')} 1/mm`,
      `ld        ${three('ld')} mm`,
      `rd        ${three('rd')}`,
      `confidence ${three('confidence', 2)}`,
    ].join('\n');
  }

  form.addEventListener('input', (e) => {
    if (!ctx.viewer) return;
    if (e.target === f.light) {
      // Choosing another light only selects it.
      const [kind, index] = f.light.value.split(':');
      selected = { kind, index: Number(index) };
      sync();
      return;
    }
    const n = (name) => Number(f[name].value);
    try {
      ctx.update((s) => {
        s.mode = f.mode.value;
        s.subsurface = f.subsurface.checked;
        s.shadows = f.shadows.checked;
        s.exposure = 2 ** n('exposure');
        s.split = f.split.checked ? { mode: f.split_mode.value, at: s.split ? s.split.at : 0.5 } : null;
        const map = f.overlay.value;
        if (!map) s.overlay = null;
        else {
          const channels = map === 'mask' ? ['Y'] : ['R', 'G', 'B'];
          const channel = channels.includes(f.overlay_channel.value) ? f.overlay_channel.value : channels[0];
          s.overlay = { map, channel, opacity: s.overlay ? n('overlay_opacity') : 0.8 };
        }
        const light = selection();
        if (!light) return;
        const l = light.kind === 'stripes' ? s.stripes[light.index] : s.spots[light.index];
        l.at.yaw_deg = n('light_yaw'); l.at.pitch_deg = n('light_pitch');
        l.intensity = n('light_intensity'); l.colour = rgb(f.light_colour.value);
        if (light.kind === 'stripes') {
          l.angle_deg = n('stripe_angle'); l.period_px = n('stripe_period');
          l.width_px = Math.min(n('stripe_width'), l.period_px); l.phase_px = n('stripe_phase');
        } else {
          l.cone_deg = n('spot_cone'); l.softness_deg = Math.min(n('spot_softness'), l.cone_deg);
        }
      });
      ctx.showNotice('');
    } catch (e) { ctx.showNotice(String(e)); }
    sync();
  });
  const addLight = (kind) => {
    const s = ctx.state();
    const white = [1, 1, 1];
    ctx.update((s) => {
      if (kind === 'stripes') {
        s.stripes.push({ at: { yaw_deg: 25, pitch_deg: 0 }, aim_mm: [0, 0, 0], period_px: 32, width_px: 8, angle_deg: 0, phase_px: 0, colour: white, intensity: 1 });
      } else {
        s.spots.push({ at: { yaw_deg: -30, pitch_deg: 20 }, aim_mm: [0, 0, 0], cone_deg: 8, softness_deg: 2, colour: white, intensity: 1 });
      }
    });
    selected = { kind, index: (kind === 'stripes' ? s.stripes : s.spots).length };
    sync();
  };
  document.getElementById('add-stripes').addEventListener('click', () => addLight('stripes'));
  document.getElementById('add-spot').addEventListener('click', () => addLight('spot'));
  document.getElementById('remove-light').addEventListener('click', () => {
    const light = selection();
    if (!light) return;
    ctx.update((s) => (light.kind === 'stripes' ? s.stripes : s.spots).splice(light.index, 1));
    selected = { kind: light.kind, index: Math.max(0, light.index - 1) };
    sync();
  });
  document.getElementById('recentre').addEventListener('click', () => {
    const light = selection();
    if (light?.kind === 'spot') { ctx.update((s) => { s.spots[light.index].aim_mm = [0, 0, 0]; }); sync(); }
  });
  window.addEventListener('resize', () => ctx.viewer && placeDivider(ctx.state()));
  form.addEventListener('input', showValues);

  // The panel works only with a face loaded.
  const enable = (on) => { for (const fs of form.querySelectorAll('fieldset')) fs.disabled = !on; };

  return { sync, selection, showProbe, enable, placeDivider, dragMovesLight: () => f.drag.value === 'light' };
}
