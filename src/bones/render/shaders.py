"""GLSL 3.30 programs of the renderer: wide lines, round points, text labels, skinned meshes."""

LINE_VS = """
#version 330
uniform mat4 mvp;
uniform vec2 viewport;      // pixels
uniform float width;        // pixels
in vec2 in_corner;          // x: 0 at a, 1 at b; y: -1 / +1 across the line
in vec3 in_a;
in vec3 in_b;
in vec4 in_ca;
in vec4 in_cb;
out vec4 v_color;
void main() {
    vec4 pa = mvp * vec4(in_a, 1.0);
    vec4 pb = mvp * vec4(in_b, 1.0);
    vec2 half_vp = viewport * 0.5;
    vec2 d = pb.xy / pb.w * half_vp - pa.xy / pa.w * half_vp;
    float len = length(d);
    d = len > 1e-6 ? d / len : vec2(1.0, 0.0);
    vec2 n = vec2(-d.y, d.x);
    vec4 p = in_corner.x < 0.5 ? pa : pb;
    vec2 off = n * in_corner.y * width * 0.5 + d * (in_corner.x * 2.0 - 1.0) * width * 0.25;
    gl_Position = p + vec4(off / half_vp * p.w, 0.0, 0.0);
    v_color = mix(in_ca, in_cb, in_corner.x);
}
"""

COLOR_FS = """
#version 330
in vec4 v_color;
out vec4 f_color;
void main() { f_color = v_color; }
"""

POINT_VS = """
#version 330
uniform mat4 mvp;
uniform vec2 viewport;
in vec2 in_corner;          // -1..1 square
in vec3 in_pos;
in vec4 in_color;
in float in_size;           // diameter in pixels
out vec4 v_color;
out vec2 v_corner;
out float v_size;
void main() {
    vec4 p = mvp * vec4(in_pos, 1.0);
    float s = in_size + 1.0;   // one pixel of antialiasing border
    gl_Position = p + vec4(in_corner * s / viewport * p.w, 0.0, 0.0);
    v_color = in_color;
    v_corner = in_corner * s * 0.5;
    v_size = in_size;
}
"""

POINT_FS = """
#version 330
in vec4 v_color;
in vec2 v_corner;
in float v_size;
out vec4 f_color;
void main() {
    float a = clamp(v_size * 0.5 - length(v_corner) + 0.5, 0.0, 1.0);
    if (a <= 0.0) discard;
    f_color = vec4(v_color.rgb, v_color.a * a);
}
"""

TEXT_VS = """
#version 330
uniform mat4 mvp;
uniform vec2 viewport;
in vec2 in_corner;          // 0..1 square, y down
in vec3 in_anchor;          // world point the label hangs from
in vec4 in_rect;            // pixel offset (x, y down) and size (w, h)
in vec4 in_uv;              // u0, v0, u1, v1 in the atlas
out vec2 v_uv;
void main() {
    vec4 p = mvp * vec4(in_anchor, 1.0);
    vec2 px = in_rect.xy + in_corner * in_rect.zw;
    vec2 ndc = floor((p.xy / p.w * 0.5 + 0.5) * viewport) + vec2(px.x, -px.y);
    gl_Position = vec4((ndc / viewport * 2.0 - 1.0) * p.w, p.z, p.w);
    v_uv = mix(in_uv.xy, in_uv.zw, in_corner);
}
"""

TEXT_FS = """
#version 330
uniform sampler2D atlas;
uniform vec4 color;
in vec2 v_uv;
out vec4 f_color;
void main() {
    float a = texture(atlas, v_uv).r;
    if (a <= 0.0) discard;
    f_color = vec4(color.rgb, color.a * a);
}
"""

MESH_VS = """
#version 330
uniform mat4 mvp;
uniform bool skinned;       // deform with the bone palette here, or take positions as given
uniform int influences;     // how many (joint, weight) pairs of the 8 are in use
uniform sampler2D palette;  // RGBA32F, 4 texels (columns of a 4x4 matrix) per bone row
uniform bool morphed;       // apply morph targets here (false: positions come morphed)
uniform int morph_stride;   // texels per entry: 1 (position delta) or 2 (and normal delta)
uniform isampler2D morph_index;   // RG32I per vertex: its first entry and entry count
uniform sampler2D morph_deltas;   // RGBA32F per entry: delta xyz and target id in w
uniform sampler2D morph_weights;  // R32F, one texel per target
in vec3 in_pos;
in vec3 in_normal;
in vec2 in_uv;
in vec4 in_color;
in ivec4 in_joints0;
in ivec4 in_joints1;
in vec4 in_weights0;
in vec4 in_weights1;
out vec3 v_pos;
out vec3 v_normal;
out vec2 v_uv;
out vec4 v_color;

mat4 bone(int j) {
    return mat4(texelFetch(palette, ivec2(0, j), 0), texelFetch(palette, ivec2(1, j), 0),
                texelFetch(palette, ivec2(2, j), 0), texelFetch(palette, ivec2(3, j), 0));
}

vec4 entry(int texel) {
    int w = textureSize(morph_deltas, 0).x;
    return texelFetch(morph_deltas, ivec2(texel % w, texel / w), 0);
}

// What carries a normal for a bone's linear part, as Skin.deform_normals has it: the
// inverse transpose scaled to unit size (the cofactor matrix, so a bone scaled to zero gives
// zero), sign-corrected for mirroring bones.
mat3 normal_matrix(mat4 m) {
    vec3 a = m[0].xyz, b = m[1].xyz, c = m[2].xyz;
    mat3 cof = mat3(cross(b, c), cross(c, a), cross(a, b));
    float size = sqrt(dot(cof[0], cof[0]) + dot(cof[1], cof[1]) + dot(cof[2], cof[2]))
                 / sqrt(3.0);
    float s = dot(a, cof[0]) < 0.0 ? -1.0 : 1.0;     // the sign of det(m)
    return size > 0.0 ? cof * (s / size) : mat3(0.0);
}

void main() {
    vec4 p = vec4(in_pos, 1.0);
    vec3 n = in_normal;
    // Morph targets first, then skinning (glTF's order): the deltas in a float texture
    // fetched by vertex id, as three.js does, kept sparse: each vertex reads only the
    // entries of the targets that move it.
    if (morphed) {
        int iw = textureSize(morph_index, 0).x;
        ivec2 span = texelFetch(morph_index, ivec2(gl_VertexID % iw, gl_VertexID / iw), 0).xy;
        for (int k = 0; k < span.y; ++k) {
            int texel = (span.x + k) * morph_stride;
            vec4 d = entry(texel);
            float w = texelFetch(morph_weights, ivec2(int(d.w), 0), 0).r;
            p.xyz += w * d.xyz;
            if (morph_stride > 1) n += w * entry(texel + 1).xyz;
        }
    }
    if (skinned) {
        mat4 m = mat4(0.0);
        mat3 nm = mat3(0.0);
        for (int k = 0; k < influences; ++k) {
            float w = k < 4 ? in_weights0[k] : in_weights1[k - 4];
            mat4 b = bone(k < 4 ? in_joints0[k] : in_joints1[k - 4]);
            m += w * b;
            nm += w * normal_matrix(b);
        }
        p = m * p;
        n = nm * n;
    }
    gl_Position = mvp * p;
    v_pos = p.xyz;
    v_normal = n;
    v_uv = in_uv;
    v_color = in_color;
}
"""

# The surface of bones.skin.Material (uniforms set by bones.render.shading.set_material):
# base colour = factor x vertex colour x texture; MASK discards under the cutoff; one white
# directional light plus a uniform ambient; the metallic-
# roughness split of glTF (diffuse colour base x 0.96 x (1 - metallic), specular colour
# F0 = mix(0.04, base, metallic)) with a Blinn-Phong lobe that a rough surface spreads into
# a broad, diffuse-like one, so that a rough metal shows its colour; emission added last.
MESH_FS = """
#version 330
uniform bool textured;
uniform bool lit;
uniform sampler2D base_color;
uniform mat3 base_uv;       // KHR_texture_transform of the base colour texture
uniform bool emissive_textured;
uniform sampler2D emissive_map;
uniform mat3 emissive_uv;
uniform vec4 base_factor;
uniform vec3 emission;      // emissive factor x strength
uniform float metallic;
uniform float roughness;
uniform int alpha_mode;     // 0 OPAQUE, 1 MASK, 2 BLEND
uniform float alpha_cutoff;
uniform vec3 light_dir;     // unit vector towards the light, world space
uniform vec3 eye;           // camera position (perspective) or direction towards it
uniform bool perspective;
uniform float ambient;
uniform float light;
uniform vec4 tint;          // multiplies the colour (ghosts of onion skinning)
in vec3 v_pos;
in vec3 v_normal;
in vec2 v_uv;
in vec4 v_color;
out vec4 f_color;
void main() {
    vec4 c = base_factor * v_color;
    if (textured) c *= texture(base_color, (base_uv * vec3(v_uv, 1.0)).xy);
    if (alpha_mode == 1 && c.a < alpha_cutoff) discard;
    if (alpha_mode != 2) c.a = 1.0;
    vec3 rgb = c.rgb;
    float len = length(v_normal);
    if (lit && len > 1e-8) {
        vec3 v = normalize(perspective ? eye - v_pos : eye);
        vec3 n = v_normal / len;
        if (!gl_FrontFacing) n = -n;              // the back of a double-sided face
        float ndl = max(dot(n, light_dir), 0.0);
        float ndh = max(dot(n, normalize(light_dir + v)), 0.0);
        float a = max(roughness * roughness, 0.02);
        float shininess = 2.0 / (a * a) - 2.0;
        float lobe = pow(ndh, shininess) * (shininess + 8.0) / 8.0 * ndl;
        vec3 f0 = mix(vec3(0.04), c.rgb, metallic);
        vec3 diffuse = c.rgb * 0.96 * (1.0 - metallic);
        vec3 specular = f0 * mix(lobe, ndl, roughness);
        rgb = (diffuse + f0) * ambient + light * (diffuse * ndl + specular);
    }
    vec3 glow = emission;
    if (emissive_textured) glow *= texture(emissive_map, (emissive_uv * vec3(v_uv, 1.0)).xy).rgb;
    f_color = vec4(rgb + glow, c.a) * tint;
}
"""
