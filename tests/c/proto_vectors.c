/* Test driver: the firmware's protocol.c on stdin commands, for the golden vectors.
 *   crc HEX | cobs HEX | uncobs HEX | uncobs_here HEX | f32 VALUE | frame TYPE SEQ HEX |
 *   parse HEX
 * (uncobs_here decodes in place, as the firmware does: output over its input)
 * One answer line per command (hex upper case, or ERR <code>). */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "protocol.h"

static proto_octet_t in[4 * PROTO_MAX_ENCODED], out[4 * PROTO_MAX_ENCODED];

static uint16_t unhex(const char* s, proto_octet_t* dst) {
  uint16_t n = 0;
  while (s[0] && s[1] && s[0] != '\n') {
    unsigned v;
    sscanf(s, "%2x", &v);
    dst[n++] = (proto_octet_t)v;
    s += 2;
  }
  return n;
}

static void put_hex(const proto_octet_t* p, long n) {
  long i;
  for (i = 0; i < n; ++i) printf("%02X", p[i] & 0xFFu);
  printf("\n");
}

int main(void) {
  static char line[1 << 15];
  char cmd[16], arg[1 << 14];
  while (fgets(line, sizeof line, stdin)) {
    arg[0] = 0;
    if (sscanf(line, "%15s %16383s", cmd, arg) < 1) continue;
    if (strcmp(cmd, "crc") == 0) {
      uint16_t n = strcmp(arg, "-") == 0 ? 0 : unhex(arg, in);
      printf("%04X\n", proto_crc16(in, n));
    } else if (strcmp(cmd, "cobs") == 0) {
      uint16_t n = unhex(arg, in);
      put_hex(out, proto_cobs_encode(in, n, out));
    } else if (strcmp(cmd, "uncobs") == 0) {
      uint16_t n = unhex(arg, in);
      int32_t r = proto_cobs_decode(in, n, out, 4u * PROTO_MAX_ENCODED);
      if (r < 0) printf("ERR %ld\n", (long)r);
      else put_hex(out, r);
    } else if (strcmp(cmd, "uncobs_here") == 0) {
      uint16_t n = unhex(arg, in);
      int32_t r = proto_cobs_decode(in, n, in, 4u * PROTO_MAX_ENCODED);
      if (r < 0) printf("ERR %ld\n", (long)r);
      else put_hex(in, r);
    } else if (strcmp(cmd, "f32") == 0) {
      proto_put_f32(out, (float)atof(arg));
      put_hex(out, 4);
    } else if (strcmp(cmd, "frame") == 0) {
      unsigned type, seq;
      char hex[1 << 14];
      uint16_t n, flen;
      hex[0] = 0;
      sscanf(line, "%*s %u %u %16383s", &type, &seq, hex);
      n = unhex(hex, in);
      flen = proto_build((uint16_t)type, (uint16_t)seq, in, n, out);
      put_hex(in, proto_cobs_encode(out, flen, in));
    } else if (strcmp(cmd, "parse") == 0) {
      uint16_t n = unhex(arg, in);
      proto_frame_t f;
      int32_t r = proto_cobs_decode(in, n, out, PROTO_MAX_FRAME);
      int rc = r < 0 ? (int)r : proto_parse(out, (uint16_t)r, &f);
      if (rc != PROTO_OK) printf("ERR %d\n", rc);
      else {
        printf("%u %u ", f.type, f.seq);
        put_hex(f.payload, f.length);
      }
    }
    fflush(stdout);
  }
  return 0;
}
