/* hope-jpeg's entry points into libjpeg-turbo (as the mozjpeg-sys crate builds it): a JPEG in
   memory decoded to interleaved RGB the way Pillow decodes it (libjpeg's defaults: the accurate
   integer IDCT, fancy upsampling), optionally scaled in the DCT domain by 1/2, 1/4 or 1/8 (what
   Pillow's `draft` asks libjpeg for). Errors come back as codes and messages, by setjmp, so
   nothing unwinds through C. The Rust side declares exactly these two functions (src/ffi.rs). */

#include <setjmp.h>
#include <stddef.h>
#include <stdio.h>
#include <string.h>

#include "jpeglib.h"
#include "jerror.h"

/* Return codes (kept in step with src/ffi.rs). */
#define HOPE_JPEG_OK 0
#define HOPE_JPEG_CORRUPT 1     /* libjpeg refused the data; the message says why */
#define HOPE_JPEG_TRUNCATED 2   /* the data ended before the image did */
#define HOPE_JPEG_COLORSPACE 3  /* CMYK or YCCK: no RGB output from libjpeg */
#define HOPE_JPEG_BUFFER 4      /* the output buffer is not width * height * 3 bytes */

struct hope_error {
  struct jpeg_error_mgr mgr;
  jmp_buf jump;
  int truncated;
  char *message;
  size_t message_cap;
};

static void keep_message(j_common_ptr cinfo) {
  struct hope_error *err = (struct hope_error *)cinfo->err;
  char text[JMSG_LENGTH_MAX];
  if (err->message_cap == 0) return;
  (*cinfo->err->format_message)(cinfo, text);
  strncpy(err->message, text, err->message_cap - 1);
  err->message[err->message_cap - 1] = '\0';
}

static void error_exit(j_common_ptr cinfo) {
  struct hope_error *err = (struct hope_error *)cinfo->err;
  keep_message(cinfo);
  longjmp(err->jump, 1);
}

/* Warnings (level -1) are what Pillow ignores too, but for the end of the data before the end of
   the image: Pillow refuses that file ("image file is truncated"), and so does this. */
static void emit_message(j_common_ptr cinfo, int level) {
  struct hope_error *err = (struct hope_error *)cinfo->err;
  if (level == -1 && cinfo->err->msg_code == JWRN_JPEG_EOF && !err->truncated) {
    err->truncated = 1;
    keep_message(cinfo);
  }
}

/* Sets up `cinfo` on `data`, reads the header and computes the output size at 1/`denom`. */
static int start(struct jpeg_decompress_struct *cinfo, struct hope_error *err,
                 const unsigned char *data, size_t len, int denom) {
  jpeg_mem_src(cinfo, data, (unsigned long)len);
  jpeg_read_header(cinfo, TRUE);
  if (cinfo->jpeg_color_space == JCS_CMYK || cinfo->jpeg_color_space == JCS_YCCK)
    return HOPE_JPEG_COLORSPACE;
  cinfo->out_color_space = JCS_RGB;
  cinfo->scale_num = 1;
  cinfo->scale_denom = (unsigned int)denom;
  jpeg_calc_output_dimensions(cinfo);
  return err->truncated ? HOPE_JPEG_TRUNCATED : HOPE_JPEG_OK;
}

static void init_error(struct jpeg_decompress_struct *cinfo, struct hope_error *err,
                       char *message, size_t message_cap) {
  memset(err, 0, sizeof(*err));
  cinfo->err = jpeg_std_error(&err->mgr);
  err->mgr.error_exit = error_exit;
  err->mgr.emit_message = emit_message;
  err->message = message;
  err->message_cap = message_cap;
  if (message_cap) message[0] = '\0';
}

/* The output size of `data` (len bytes) decoded at 1/`denom` (1, 2, 4 or 8). */
int hope_jpeg_size(const unsigned char *data, size_t len, int denom, unsigned *width,
                   unsigned *height, char *message, size_t message_cap) {
  struct jpeg_decompress_struct cinfo;
  struct hope_error err;
  volatile int code = HOPE_JPEG_CORRUPT;
  init_error(&cinfo, &err, message, message_cap);
  jpeg_create_decompress(&cinfo);
  if (setjmp(err.jump) == 0) {
    code = start(&cinfo, &err, data, len, denom);
    *width = cinfo.output_width;
    *height = cinfo.output_height;
  }
  jpeg_destroy_decompress(&cinfo);
  return code;
}

/* Decodes `data` at 1/`denom` into `rgb`, which holds exactly `cap` bytes: the output size
   hope_jpeg_size gives, times 3. */
int hope_jpeg_decode(const unsigned char *data, size_t len, int denom, unsigned char *rgb,
                     size_t cap, char *message, size_t message_cap) {
  struct jpeg_decompress_struct cinfo;
  struct hope_error err;
  volatile int code = HOPE_JPEG_CORRUPT;
  init_error(&cinfo, &err, message, message_cap);
  jpeg_create_decompress(&cinfo);
  if (setjmp(err.jump) == 0) {
    code = start(&cinfo, &err, data, len, denom);
    if (code == HOPE_JPEG_OK) {
      size_t row = (size_t)cinfo.output_width * 3;
      if (row * cinfo.output_height != cap) {
        code = HOPE_JPEG_BUFFER;
      } else {
        jpeg_start_decompress(&cinfo);
        while (cinfo.output_scanline < cinfo.output_height && !err.truncated) {
          JSAMPROW line = rgb + row * cinfo.output_scanline;
          jpeg_read_scanlines(&cinfo, &line, 1);
        }
        /* Data that ends early, even just before the end marker, is refused (so is it by
           Pillow: "image file is truncated"). */
        if (!err.truncated) jpeg_finish_decompress(&cinfo);
        code = err.truncated ? HOPE_JPEG_TRUNCATED : HOPE_JPEG_OK;
      }
    }
  }
  jpeg_destroy_decompress(&cinfo);
  return code;
}
